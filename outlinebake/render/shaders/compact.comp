#version 430
// Tile classification, step 2: one work group compacts the tile flags into tile
// lists, in tile order (a prefix sum, so a list does not depend on thread timing
// and its tiles are walked in the order the full pass walks them), and writes
// each list's indirect dispatch size. List A: the masked tiles (for masked AO).
// With LISTS == 5 (the masked blur) also the blur's lists, two per pass: the
// tiles it runs on whole, and the half tiles ("strips") that are enough where
// the blur reaches only the near half of a tile (u_strips). The horizontal
// pass: the tiles within u_reach tiles in x of a masked tile (whole where one is
// nearer than u_reach, or on both sides; else the half facing it). The vertical
// pass: the same, in y, of the tiles the horizontal pass writes. An entry is
// x | side << 15 | y << 16 (side: 0 the low half, 1 the high half, of a strip).
// Compiled with CODES, the step before it: one invocation per tile works out
// which of those lists the tile is on (in parallel, from the flags around it).
layout(local_size_x = GROUP) in;
layout(std430, binding = 0) writeonly buffer ListA {
    uint a_groups[3];   // indirect dispatch: (tiles, 1, 1)
    uint a_pad;
    uint a_tiles[];
};
layout(std430, binding = 1) readonly buffer Flags {
    uint flags[];
};
#if LISTS == 5
layout(std430, binding = 2) writeonly buffer ListH {
    uint h_groups[3];
    uint h_pad;
    uint h_tiles[];
};
layout(std430, binding = 3) writeonly buffer ListHStrips {
    uint hs_groups[3];
    uint hs_pad;
    uint hs_tiles[];
};
layout(std430, binding = 4) writeonly buffer ListV {
    uint v_groups[3];
    uint v_pad;
    uint v_tiles[];
};
layout(std430, binding = 5) writeonly buffer ListVStrips {
    uint vs_groups[3];
    uint vs_pad;
    uint vs_tiles[];
};
#endif
// each tile's lists (bits, see code()), written by the CODES step
layout(std430, binding = 6) buffer Codes {
    uint codes[];
};
uniform int u_tiles;
uniform int u_tiles_x;
uniform int u_reach;
uniform int u_strips;
shared uvec4 sums[GROUP];  // (A, horizontal whole, horizontal strips, vertical whole)
shared uint sums_vs[GROUP];  // vertical strips

// bit 0: masked; 1 / 2: horizontal whole / strip, 3 / 4: vertical whole / strip;
// 5 / 6: the strip's side, horizontal / vertical
uint code(uint i, uint w, uint h) {
    uint c = flags[i];
#if LISTS == 5
    int x = int(i % w), y = int(i / w);
    int d = u_reach;
    bool h_lo = false, h_hi = false, h_in = false;
    bool v_lo = false, v_hi = false, v_in = false;
    for (int dy = -d; dy <= d; ++dy) {
        int yy = y + dy;
        if (yy < 0 || yy >= int(h)) continue;
        bool lo = false, hi = false, in_ = false;
        for (int dx = -d; dx <= d; ++dx) {
            int xx = x + dx;
            if (xx < 0 || xx >= int(w) || flags[uint(yy) * w + uint(xx)] == 0u) continue;
            if (dx == -d) lo = true;
            else if (dx == d) hi = true;
            else in_ = true;
        }
        if (dy == 0) {
            h_lo = lo;
            h_hi = hi;
            h_in = in_;
        }
        if (lo || hi || in_) {  // the horizontal pass writes tile (x, yy)
            if (dy == -d) v_lo = true;
            else if (dy == d) v_hi = true;
            else v_in = true;
        }
    }
    bool h_whole = h_in || (h_lo && h_hi) || (u_strips == 0 && (h_lo || h_hi));
    bool v_whole = v_in || (v_lo && v_hi) || (u_strips == 0 && (v_lo || v_hi));
    if (h_whole) c |= 2u;
    else if (h_lo || h_hi) c |= 4u | (h_hi ? 32u : 0u);
    if (v_whole) c |= 8u;
    else if (v_lo || v_hi) c |= 16u | (v_hi ? 64u : 0u);
#endif
    return c;
}

#ifdef CODES
// step 2a, in parallel: each tile's lists from the flags around it
void main() {
    uint i = gl_GlobalInvocationID.x;
    uint n = uint(u_tiles);
    if (i >= n) return;
    uint w = uint(u_tiles_x);
    codes[i] = code(i, w, (n + w - 1u) / w);
}
#else
void main() {
    uint t = gl_LocalInvocationID.x;
    uint n = uint(u_tiles);
    uint w = uint(u_tiles_x);
    uint h = (n + w - 1u) / w;
    uint per = (n + uint(GROUP) - 1u) / uint(GROUP);
    uint start = min(t * per, n);
    uint end = min(start + per, n);
    uvec4 c = uvec4(0u);
    uint c_vs = 0u;
    for (uint i = start; i < end; ++i) {
#if LISTS == 5
        uint k = codes[i];
#else
        uint k = flags[i];
#endif
        c += uvec4(k, k >> 1u, k >> 2u, k >> 3u) & 1u;
        c_vs += (k >> 4u) & 1u;
    }
    sums[t] = c;
    sums_vs[t] = c_vs;
    barrier();
    for (uint off = 1u; off < uint(GROUP); off <<= 1u) {  // inclusive scans (Hillis-Steele)
        uvec4 v = t >= off ? sums[t - off] : uvec4(0u);
        uint v_vs = t >= off ? sums_vs[t - off] : 0u;
        barrier();
        sums[t] += v;
        sums_vs[t] += v_vs;
        barrier();
    }
    uvec4 slot = sums[t] - c;
    uint slot_vs = sums_vs[t] - c_vs;
    for (uint i = start; i < end; ++i) {
        uint id = (i % w) | ((i / w) << 16u);
#if LISTS == 5
        uint k = codes[i];
#else
        uint k = flags[i];
#endif
        if ((k & 1u) != 0u) a_tiles[slot.x++] = id;
#if LISTS == 5
        if ((k & 2u) != 0u) h_tiles[slot.y++] = id;
        if ((k & 4u) != 0u) hs_tiles[slot.z++] = id | ((k >> 5u) & 1u) << 15u;
        if ((k & 8u) != 0u) v_tiles[slot.w++] = id;
        if ((k & 16u) != 0u) vs_tiles[slot_vs++] = id | ((k >> 6u) & 1u) << 15u;
#endif
    }
    if (t == uint(GROUP) - 1u) {
        uvec4 total = sums[t];
        a_groups = uint[3](total.x, 1u, 1u);
#if LISTS == 5
        h_groups = uint[3](total.y, 1u, 1u);
        hs_groups = uint[3](total.z, 1u, 1u);
        v_groups = uint[3](total.w, 1u, 1u);
        vs_groups = uint[3](sums_vs[t], 1u, 1u);
#endif
    }
}
#endif
