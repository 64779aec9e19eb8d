#version 430
// Separable depth-aware (bilateral) blur of an AO image over tiles; u_direction
// picks the axis. u_use_list = 0: every tile, every pixel (the full blur).
// u_use_list = 1, the blur of masked AO: one work group per entry of a tile list,
// dispatched indirectly: the tiles within the blur's reach, along the pass's axis
// (horizontal: in x; vertical: in x and y, where the horizontal pass left values
// below 1), of a tile where masked AO is below 1 (compact.comp). Both targets were
// cleared to 1. Where every tap reads 1 the blur is exactly 1 (sum == wsum below),
// so every pixel left out holds the full blur's value and the listed ones run the
// same code: the same bits. No test in the shader: on a CPU rasteriser (llvmpipe)
// every lane runs both sides of a branch, so only the list skips work.
#ifdef STRIP  // a half tile per work group: TILE x STRIP invocations, STRIP = TILE / 2
layout(local_size_x = TILE, local_size_y = STRIP) in;
#else
layout(local_size_x = TILE, local_size_y = TILE) in;
#endif
uniform sampler2D u_input;
uniform sampler2D u_position;
uniform ivec2 u_direction;
uniform int u_blur_radius;
uniform float u_spatial[33];   // exp(-i^2 / (2 sigma^2)), i = 0..radius
uniform float u_inv_depth_scale;  // 1 / the view-space depth difference that halves a weight
uniform int u_use_list;
uniform ivec2 u_size;
layout(std430, binding = 0) readonly buffer Tiles {
    uint groups[3];
    uint pad;
    uint tiles[];
};
layout(r32f, binding = 0) uniform writeonly image2D u_out;

void main() {
    uvec2 tile = gl_WorkGroupID.xy;
    uint side = 0u;
    if (u_use_list != 0) {
        uint t = tiles[gl_WorkGroupID.x];
        tile = uvec2(t & 0x7FFFu, t >> 16u);
        side = (t >> 15u) & 1u;
    }
#ifdef STRIP
    // the half of the tile on side `side` of the pass's axis: columns for the
    // horizontal pass (STRIP columns of TILE rows, two rows per row of invocations,
    // so that every row of invocations is full), rows for the vertical one
    uvec2 l = gl_LocalInvocationID.xy;
    const uint S = uint(STRIP);
    uvec2 at = u_direction.x != 0 ? uvec2(side * S + l.x % S, 2u * l.y + l.x / S)
                                  : uvec2(l.x, side * S + l.y);
    ivec2 px = ivec2(tile * uint(TILE) + at);
#else
    ivec2 px = ivec2(tile * uint(TILE) + gl_LocalInvocationID.xy);
#endif
    if (any(greaterThanEqual(px, u_size))) return;
    vec4 c = texelFetch(u_position, px, 0);
    float result;
    if (c.w == 0.0) {
        result = texelFetch(u_input, px, 0).r;
    } else {
        float sum = 0.0;
        float wsum = 0.0;
        for (int i = -u_blur_radius; i <= u_blur_radius; ++i) {
            ivec2 q = clamp(px + i * u_direction, ivec2(0), u_size - 1);
            vec4 p = texelFetch(u_position, q, 0);
            float dz = (p.z - c.z) * u_inv_depth_scale;
            float w = p.w * u_spatial[abs(i)] * exp2(-dz * dz);
            sum += w * texelFetch(u_input, q, 0).r;
            wsum += w;
        }
        // all taps 1 gives sum == wsum: exactly 1 on every driver, however it divides
        result = sum == wsum ? 1.0 : sum / wsum;
    }
    imageStore(u_out, px, vec4(result));
}
