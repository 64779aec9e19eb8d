#version 430
// Tile classification, step 1: one invocation per tile reads the tile's counts
// until it finds a masked pixel and sets the tile's flag (row-major from the
// bottom-left tile). No shared memory or barriers: on a CPU rasteriser (llvmpipe)
// a barrier costs more than the 64 reads it would spread.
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
    ivec2 base = ivec2(int(i) % u_tiles_x, int(i) / u_tiles_x) * TILE;
    // four counts a read: the 2x2 texels around a texel corner (textureGather
    // returns them unfiltered; past the image's edge the clamp repeats the edge
    // texels, which are the same tile's)
    vec2 inv = 1.0 / vec2(u_size);
    uint masked = 0u;
    for (int y = 1; y < TILE && masked == 0u; y += 2)
        for (int x = 1; x < TILE; x += 2) {
            vec4 c = textureGather(u_count, vec2(base + ivec2(x, y)) * inv, 0);
            if (any(greaterThanEqual(c, vec4(u_threshold)))) { masked = 1u; break; }
        }
    flags[i] = masked;
}
