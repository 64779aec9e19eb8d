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
    ivec2 top = min(base + TILE, u_size);
    uint masked = 0u;
    for (int y = base.y; y < top.y && masked == 0u; ++y)
        for (int x = base.x; x < top.x; ++x)
            if (texelFetch(u_count, ivec2(x, y), 0).r >= u_threshold) { masked = 1u; break; }
    flags[i] = masked;
}
