#version 430
// Tile classification: one work group per tile; a tile that holds a masked
// pixel appends its index to the tile list and bumps the indirect dispatch size.
layout(local_size_x = TILE, local_size_y = TILE) in;
uniform sampler2D u_count;
uniform ivec2 u_size;
uniform float u_threshold;
layout(std430, binding = 0) buffer Tiles {
    uint groups[3];   // indirect dispatch: (masked tiles, 1, 1)
    uint pad;
    uint tiles[];
};
shared uint any_masked;
void main() {
    if (gl_LocalInvocationIndex == 0u) any_masked = 0u;
    barrier();
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    if (all(lessThan(px, u_size)) && texelFetch(u_count, px, 0).r >= u_threshold)
        atomicOr(any_masked, 1u);
    barrier();
    if (gl_LocalInvocationIndex == 0u && any_masked != 0u) {
        uint slot = atomicAdd(groups[0], 1u);
        tiles[slot] = gl_WorkGroupID.x | (gl_WorkGroupID.y << 16u);
    }
}
