#version 430
// AO over tiles. u_use_list = 1: one work group per entry of the tile list
// (dispatched indirectly, so unmasked tiles cost nothing), and pixels outside
// the mask read as unoccluded without computing. u_use_list = 0: every tile (full AO baseline).
layout(local_size_x = TILE, local_size_y = TILE) in;
#include "alchemy.glsl"
uniform int u_use_list;
uniform sampler2D u_count;
uniform float u_threshold;
layout(std430, binding = 0) readonly buffer Tiles {
    uint groups[3];
    uint pad;
    uint tiles[];
};
layout(r32f, binding = 0) uniform writeonly image2D u_ao;
void main() {
    uvec2 tile = gl_WorkGroupID.xy;
    if (u_use_list != 0) {
        uint t = tiles[gl_WorkGroupID.x];
        tile = uvec2(t & 0xFFFFu, t >> 16u);
    }
    ivec2 px = ivec2(tile * uint(TILE) + gl_LocalInvocationID.xy);
    if (any(greaterThanEqual(px, u_size))) return;
    // on a listed tile, only the masked pixels compute (lanes of a row that are all
    // unmasked skip the samples); the others read as unoccluded
    float a = 1.0;
    if (u_use_list == 0 || texelFetch(u_count, px, 0).r >= u_threshold) a = alchemy_ao(px);
    imageStore(u_ao, px, vec4(a));
}
