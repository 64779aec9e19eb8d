#version 430
// Separable depth-aware (bilateral) blur of an AO image over tiles; u_direction
// picks the axis. u_use_list = 0: every tile, every pixel (the full blur).
// u_use_list = 1, the blur of masked AO: one work group per entry of the blur tile
// list (the masked tiles dilated by the blur radius, dispatched indirectly), and
// only the pixels within the blur radius of a masked pixel compute; both targets
// were cleared to 1. Masked AO is exactly 1 off the mask, and where every tap reads
// 1 the blur is exactly 1 (sum == wsum below), so every pixel left out holds the
// full blur's value and the computed ones run the same code: the same bits.
//   horizontal pass: a pixel computes when a tap along x is masked (the count), and
//     tags its result with the sign bit (exact: the vertical pass takes |x|);
//   vertical pass: a pixel computes when a tap along y is tagged; else it stays 1.
layout(local_size_x = TILE, local_size_y = TILE) in;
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
layout(std430, binding = 1) readonly buffer Flags {
    uint flags[];   // masked tiles (classify)
};
uniform int u_reach_x;   // > 0: list mode, horizontal pass: tiles this far from a masked
                         // tile in x (their rows hold no pixel below 1) keep the cleared 1
uniform int u_tiles_x;
uniform sampler2D u_count;
uniform float u_threshold;
layout(r32f, binding = 0) uniform writeonly image2D u_out;

float tap(ivec2 q) {
    float v = texelFetch(u_input, q, 0).r;
    // the vertical pass of the list takes the horizontal pass's tags off (they are
    // sign bits on values >= +0: exact)
    return u_use_list != 0 && u_direction.y != 0 ? abs(v) : v;
}
void main() {
    uvec2 tile = gl_WorkGroupID.xy;
    if (u_use_list != 0) {
        uint t = tiles[gl_WorkGroupID.x];
        tile = uvec2(t & 0xFFFFu, t >> 16u);
        if (u_reach_x > 0) {
            bool near = false;
            for (int dx = -u_reach_x; dx <= u_reach_x; ++dx) {
                int x = int(tile.x) + dx;
                if (x >= 0 && x < u_tiles_x && flags[tile.y * uint(u_tiles_x) + uint(x)] != 0u)
                    near = true;
            }
            if (!near) return;
        }
    }
    ivec2 px = ivec2(tile * uint(TILE) + gl_LocalInvocationID.xy);
    if (any(greaterThanEqual(px, u_size))) return;
    bool horizontal = u_direction.x != 0;
    if (u_use_list != 0) {
        bool near = false;
        for (int i = -u_blur_radius; i <= u_blur_radius && !near; ++i) {
            ivec2 q = clamp(px + i * u_direction, ivec2(0), u_size - 1);
            near = horizontal ? texelFetch(u_count, q, 0).r >= u_threshold
                              : (floatBitsToUint(texelFetch(u_input, q, 0).r) >> 31u) != 0u;
        }
        if (!near) return;  // the cleared 1 is this pixel's value
    }
    vec4 c = texelFetch(u_position, px, 0);
    float result;
    if (c.w == 0.0) {
        result = tap(px);
    } else {
        float sum = 0.0;
        float wsum = 0.0;
        for (int i = -u_blur_radius; i <= u_blur_radius; ++i) {
            ivec2 q = clamp(px + i * u_direction, ivec2(0), u_size - 1);
            vec4 p = texelFetch(u_position, q, 0);
            float dz = (p.z - c.z) * u_inv_depth_scale;
            float w = p.w * u_spatial[abs(i)] * exp2(-dz * dz);
            sum += w * tap(q);
            wsum += w;
        }
        // all taps 1 gives sum == wsum: exactly 1 on every driver, however it divides
        result = sum == wsum ? 1.0 : sum / wsum;
    }
    if (u_use_list != 0 && horizontal)
        result = uintBitsToFloat(floatBitsToUint(result) | 0x80000000u);
    imageStore(u_out, px, vec4(result));
}
