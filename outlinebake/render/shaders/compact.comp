#version 430
// Tile classification, step 2: one work group compacts the flags into the tile
// list, in tile order (a prefix sum, so the list does not depend on thread
// timing and masked AO walks the image in the same order as full AO), and
// writes the indirect dispatch size.
layout(local_size_x = 1024) in;
layout(std430, binding = 0) writeonly buffer Tiles {
    uint groups[3];   // indirect dispatch: (masked tiles, 1, 1)
    uint pad;
    uint tiles[];
};
layout(std430, binding = 1) readonly buffer Flags {
    uint flags[];
};
uniform int u_tiles;
uniform int u_tiles_x;
shared uint sums[1024];
void main() {
    uint t = gl_LocalInvocationID.x;
    uint n = uint(u_tiles);
    uint per = (n + 1023u) / 1024u;
    uint start = min(t * per, n);
    uint end = min(start + per, n);
    uint c = 0u;
    for (uint i = start; i < end; ++i) c += flags[i];
    sums[t] = c;
    barrier();
    for (uint off = 1u; off < 1024u; off <<= 1u) {  // inclusive scan (Hillis-Steele)
        uint v = t >= off ? sums[t - off] : 0u;
        barrier();
        sums[t] += v;
        barrier();
    }
    uint slot = sums[t] - c;
    uint w = uint(u_tiles_x);
    for (uint i = start; i < end; ++i) {
        if (flags[i] != 0u) {
            tiles[slot] = (i % w) | ((i / w) << 16u);
            slot += 1u;
        }
    }
    if (t == 1023u) {
        groups[0] = sums[1023];
        groups[1] = 1u;
        groups[2] = 1u;
    }
}
