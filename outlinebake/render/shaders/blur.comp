#version 430
// Separable depth-aware (bilateral) blur of an AO image over tiles; u_direction
// picks the axis. Without HALVES: every tile, every pixel (the full blur).
// With HALVES (= TILE / 2), the blur of masked AO: two half tiles per work group,
// entries of a list of half tiles dispatched indirectly (compact.comp): the
// tiles within the blur's reach, along the pass's axis (horizontal: in x;
// vertical: in y of those the horizontal pass wrote), of a tile where masked AO
// is below 1, whole or, where the taps reach only the near half of a tile, that
// half. Both targets were cleared to 1. Where every tap reads 1 the blur is
// exactly 1 (sum == wsum below), so every pixel left out holds the full blur's
// value and the listed ones run the same code: the same bits. No test in the
// shader: on a CPU rasteriser (llvmpipe) every lane runs both sides of a branch,
// so only the list skips work. The halves of one list go in tile order, so
// that a ring tile's half runs beside its neighbours (a separate list of the
// halves alone ran at twice the cost per pixel: its texels were cold).
layout(local_size_x = TILE, local_size_y = TILE) in;
uniform sampler2D u_input;
uniform sampler2D u_position;
uniform ivec2 u_direction;
uniform int u_blur_radius;
uniform float u_spatial[33];   // exp(-i^2 / (2 sigma^2)), i = 0..radius
uniform float u_inv_depth_scale;  // 1 / the view-space depth difference that halves a weight
uniform ivec2 u_size;
layout(std430, binding = 0) readonly buffer Halves {
    uint groups[3];
    uint count;  // halves listed
    uint halves[];
};
layout(r32f, binding = 0) uniform writeonly image2D u_out;

void main() {
#ifdef HALVES
    // entries 2 g and 2 g + 1: x | half << 14 | y << 16; half 0 / 1: the lower /
    // upper rows (TILE x HALVES), 2 / 3: the left / right columns (HALVES x TILE,
    // two rows of them per row of invocations, so that every row is full)
    uvec2 l = gl_LocalInvocationID.xy;
    const uint S = uint(HALVES);
    uint e = 2u * gl_WorkGroupID.x + l.y / S;
    if (e >= count) return;
    uint t = halves[e];
    uvec2 tile = uvec2(t & 0x3FFFu, t >> 16u);
    uint half_ = (t >> 14u) & 3u;
    uint row = l.y % S;
    uvec2 at = half_ < 2u ? uvec2(l.x, half_ * S + row)
                          : uvec2((half_ - 2u) * S + l.x % S, 2u * row + l.x / S);
    ivec2 px = ivec2(tile * uint(TILE) + at);
#else
    ivec2 px = ivec2(gl_WorkGroupID.xy * uint(TILE) + gl_LocalInvocationID.xy);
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
