#version 430
// Tile classification, step 1: one work group per tile; a tile that holds a
// masked pixel sets its flag (row-major from the bottom-left tile).
layout(local_size_x = TILE, local_size_y = TILE) in;
uniform sampler2D u_count;
uniform ivec2 u_size;
uniform float u_threshold;
layout(std430, binding = 1) writeonly buffer Flags {
    uint flags[];
};
shared uint any_masked;
void main() {
    if (gl_LocalInvocationIndex == 0u) any_masked = 0u;
    barrier();
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    if (all(lessThan(px, u_size)) && texelFetch(u_count, px, 0).r >= u_threshold)
        atomicOr(any_masked, 1u);
    barrier();
    if (gl_LocalInvocationIndex == 0u)
        flags[gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x] = any_masked;
}
