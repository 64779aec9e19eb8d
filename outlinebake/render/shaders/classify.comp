#version 430
// Tile classification, step 1: one invocation per tile reads the tile's counts
// until it has found a masked pixel in each quarter of it (TILE / 2 pixels
// square), and sets the tile's flags (row-major from the bottom-left tile; bit
// 1 << (2 b + a) for the quarter a = 1 on the right, b = 1 at the top). No shared
// memory or barriers: on a CPU rasteriser (llvmpipe) a barrier costs more than
// the reads it would spread.
layout(local_size_x = 64) in;
uniform sampler2D u_count;
uniform ivec2 u_size;
uniform float u_threshold;
uniform int u_tiles_x;
uniform int u_tiles;
layout(std430, binding = 1) writeonly buffer Flags {
    uint flags[];
};
void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(u_tiles)) return;
    const int S = TILE / 2;  // a quarter's edge, even
    const int G = S / 2;  // reads along a quarter's edge
    ivec2 base = ivec2(int(i) % u_tiles_x, int(i) / u_tiles_x) * TILE;
    vec2 inv = 1.0 / vec2(u_size);
    uint bits = 0u;
    // four counts a read: the 2x2 texels around a texel corner (textureGather
    // returns them unfiltered; where the upper ones lie past the image's edge the
    // clamp repeats the lower ones). Read j of each quarter in turn: a tile
    // masked all over is done after four reads.
    for (int j = 0; j < G * G && bits != 15u; ++j) {
        for (int q = 0; q < 4; ++q) {
            ivec2 lo = base + ivec2(q & 1, q >> 1) * S + 2 * ivec2(j % G, j / G);
            if (any(greaterThanEqual(lo, u_size))) continue;  // wholly past the edge
            vec4 c = textureGather(u_count, vec2(lo + 1) * inv, 0);
            if (any(greaterThanEqual(c, vec4(u_threshold)))) bits |= 1u << uint(q);
        }
    }
    flags[i] = bits;
}
