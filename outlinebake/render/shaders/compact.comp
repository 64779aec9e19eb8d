#version 430
// Tile classification, step 2: one work group compacts the flags into two tile
// lists, in tile order (a prefix sum, so the lists do not depend on thread timing
// and the tiles are walked in the order full AO walks them), and writes their
// indirect dispatch sizes: the masked tiles (for AO), and the masked tiles with
// every tile within u_dilate tiles of one (for the blur, whose taps reach that far).
layout(local_size_x = 1024) in;
layout(std430, binding = 0) writeonly buffer Tiles {
    uint groups[3];   // indirect dispatch: (masked tiles, 1, 1)
    uint pad;
    uint tiles[];
};
layout(std430, binding = 1) readonly buffer Flags {
    uint flags[];
};
layout(std430, binding = 2) writeonly buffer BlurTiles {
    uint blur_groups[3];   // indirect dispatch: (dilated tiles, 1, 1)
    uint blur_pad;
    uint blur_tiles[];
};
uniform int u_tiles;
uniform int u_tiles_x;
uniform int u_dilate;
shared uint sums[1024];
shared uint dsums[1024];

uint dilated(uint i, uint w, uint h) {
    int x = int(i % w), y = int(i / w);
    int d = u_dilate;
    for (int yy = max(y - d, 0); yy <= min(y + d, int(h) - 1); ++yy)
        for (int xx = max(x - d, 0); xx <= min(x + d, int(w) - 1); ++xx)
            if (flags[uint(yy) * w + uint(xx)] != 0u) return 1u;
    return 0u;
}

void main() {
    uint t = gl_LocalInvocationID.x;
    uint n = uint(u_tiles);
    uint w = uint(u_tiles_x);
    uint h = (n + w - 1u) / w;
    uint per = (n + 1023u) / 1024u;
    uint start = min(t * per, n);
    uint end = min(start + per, n);
    uint c = 0u, dc = 0u;
    for (uint i = start; i < end; ++i) {
        c += flags[i];
        dc += dilated(i, w, h);
    }
    sums[t] = c;
    dsums[t] = dc;
    barrier();
    for (uint off = 1u; off < 1024u; off <<= 1u) {  // inclusive scans (Hillis-Steele)
        uint v = t >= off ? sums[t - off] : 0u;
        uint dv = t >= off ? dsums[t - off] : 0u;
        barrier();
        sums[t] += v;
        dsums[t] += dv;
        barrier();
    }
    uint slot = sums[t] - c;
    uint dslot = dsums[t] - dc;
    for (uint i = start; i < end; ++i) {
        uint id = (i % w) | ((i / w) << 16u);
        if (flags[i] != 0u) {
            tiles[slot] = id;
            slot += 1u;
        }
        if (dilated(i, w, h) != 0u) {
            blur_tiles[dslot] = id;
            dslot += 1u;
        }
    }
    if (t == 1023u) {
        groups[0] = sums[1023];
        groups[1] = 1u;
        groups[2] = 1u;
        blur_groups[0] = dsums[1023];
        blur_groups[1] = 1u;
        blur_groups[2] = 1u;
    }
}
