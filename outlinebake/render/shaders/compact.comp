#version 430
// Tile classification, step 2: one work group compacts the tile flags into tile
// lists, in tile order (a prefix sum, so a list does not depend on thread timing
// and its tiles are walked in the order the full pass walks them), and writes
// each list's indirect dispatch size. List A: the tiles with a masked quarter
// (for masked AO), entries x | y << 16. With LISTS == 3 (the masked blur) also a
// list of half tiles per blur pass (two per work group; the count of halves in
// `pad`). The horizontal pass needs the quarters within u_reach quarters in x of
// a masked quarter (elsewhere every tap along x reads 1), the vertical pass
// those within u_reach quarters in y of those (elsewhere every tap along y reads
// a 1 the horizontal pass left); each pass lists, per tile, the halves that
// cover its quarters: a row or a column of two quarters, a single quarter, as
// that half; three, four or two diagonal ones as both row halves. An entry is
// x | half << 14 | y << 16, half 0 / 1 the lower / upper rows, 2 / 3 the left /
// right columns, in tile order and, in a tile, by half. Compiled with CODES,
// the step before it: one invocation per tile works out, in parallel from the
// flags around it, which of its quarters each pass needs.
layout(local_size_x = GROUP) in;
layout(std430, binding = 0) writeonly buffer ListA {
    uint a_groups[3];   // indirect dispatch: (tiles, 1, 1)
    uint a_pad;
    uint a_tiles[];
};
layout(std430, binding = 1) readonly buffer Flags {
    uint flags[];
};
#if LISTS == 3
layout(std430, binding = 2) writeonly buffer ListH {
    uint h_groups[3];   // (halves / 2 rounded up, 1, 1)
    uint h_count;       // halves
    uint h_halves[];
};
layout(std430, binding = 3) writeonly buffer ListV {
    uint v_groups[3];
    uint v_count;
    uint v_halves[];
};
#endif
// the quarters each pass needs of each tile, written by the CODES step
layout(std430, binding = 4) buffer Codes {
    uint codes[];
};
uniform int u_tiles;
uniform int u_tiles_x;
uniform int u_reach;
shared uvec3 sums[GROUP];  // entries of (A, horizontal, vertical)

// the halves (bit k: half k) that cover a tile's quarters (bit 2 b + a)
uint cover(uint quarters) {
    if (quarters == 0u) return 0u;
    if ((quarters & 12u) == 0u) return 1u;  // in the lower row
    if ((quarters & 3u) == 0u) return 2u;  // in the upper row
    if (quarters == 5u) return 4u;  // the left column
    if (quarters == 10u) return 8u;  // the right column
    return 3u;
}

#ifdef CODES
// bit 0: a masked quarter; bits 1-4 the quarters the horizontal pass needs, 5-8
// those the vertical pass needs
void main() {
    uint i = gl_GlobalInvocationID.x;
    uint n = uint(u_tiles);
    if (i >= n) return;
    int w = u_tiles_x;
    int h = (int(n) + w - 1) / w;
    int x = int(i) % w, y = int(i) / w;
    int k = (u_reach + 1) / 2;  // tiles that hold a quarter within the reach
    uint hq = 0u, vq = 0u;
    for (int ty = max(y - k, 0); ty <= min(y + k, h - 1); ++ty) {
        for (int tx = max(x - k, 0); tx <= min(x + k, w - 1); ++tx) {
            uint f = flags[uint(ty * w + tx)];
            for (int p = 0; p < 4; ++p) {  // a masked quarter of tile (tx, ty)
                if ((f & (1u << uint(p))) == 0u) continue;
                ivec2 d0 = ivec2(2 * (tx - x) + (p & 1), 2 * (ty - y) + (p >> 1));
                for (int q = 0; q < 4; ++q) {  // against each quarter of this tile
                    ivec2 d = abs(d0 - ivec2(q & 1, q >> 1));
                    if (d.x <= u_reach && d.y <= u_reach) {
                        vq |= 1u << uint(q);  // within the reach in x, then in y
                        if (d.y == 0) hq |= 1u << uint(q);  // along the row
                    }
                }
            }
        }
    }
    codes[i] = (flags[i] != 0u ? 1u : 0u) | hq << 1u | vq << 5u;
}
#else
void main() {
    uint t = gl_LocalInvocationID.x;
    uint n = uint(u_tiles);
    uint w = uint(u_tiles_x);
    uint per = (n + uint(GROUP) - 1u) / uint(GROUP);
    uint start = min(t * per, n);
    uint end = min(start + per, n);
    uvec3 c = uvec3(0u);
    for (uint i = start; i < end; ++i) {
#if LISTS == 3
        uint k = codes[i];
        c += uvec3(k & 1u, bitCount(cover((k >> 1u) & 15u)), bitCount(cover(k >> 5u)));
#else
        c.x += flags[i] != 0u ? 1u : 0u;
#endif
    }
    sums[t] = c;
    barrier();
    for (uint off = 1u; off < uint(GROUP); off <<= 1u) {  // inclusive scans (Hillis-Steele)
        uvec3 v = t >= off ? sums[t - off] : uvec3(0u);
        barrier();
        sums[t] += v;
        barrier();
    }
    uvec3 slot = sums[t] - c;
    for (uint i = start; i < end; ++i) {
        uint id = (i % w) | ((i / w) << 16u);
#if LISTS == 3
        uint k = codes[i];
        if ((k & 1u) != 0u) a_tiles[slot.x++] = id;
        uint ch = cover((k >> 1u) & 15u), cv = cover(k >> 5u);
        for (uint half_ = 0u; half_ < 4u; ++half_) {
            if ((ch & (1u << half_)) != 0u) h_halves[slot.y++] = id | half_ << 14u;
            if ((cv & (1u << half_)) != 0u) v_halves[slot.z++] = id | half_ << 14u;
        }
#else
        if (flags[i] != 0u) a_tiles[slot.x++] = id;
#endif
    }
    if (t == uint(GROUP) - 1u) {
        uvec3 total = sums[t];
        a_groups = uint[3](total.x, 1u, 1u);
#if LISTS == 3
        h_groups = uint[3]((total.y + 1u) / 2u, 1u, 1u);  // two halves per work group
        h_count = total.y;
        v_groups = uint[3]((total.z + 1u) / 2u, 1u, 1u);
        v_count = total.z;
#endif
    }
}
#endif
