#version 430
// Tile classification, step 2: one work group compacts the tile flags into tile
// lists, in tile order (a prefix sum, so a list does not depend on thread timing
// and its tiles are walked in the order the full pass walks them), and writes
// each list's indirect dispatch size. List A: the masked tiles (for masked AO),
// entries x | y << 16. With LISTS == 3 (the masked blur) also a list of half
// tiles per blur pass (two per work group; the count of halves in `pad`): the
// horizontal pass's, of the tiles within u_reach tiles in x of a masked tile; the
// vertical pass's, of the tiles within u_reach tiles in y of those. A tile with
// one nearer than u_reach, or on both sides, is listed whole (its lower and upper
// rows as two entries); one with a tile only u_reach tiles away, on one side,
// where the blur's taps reach at most the near half of it (u_strips), as that
// half only: its columns (horizontal pass) or its rows (vertical). An entry is
// x | half << 14 | y << 16, half 0 / 1 the lower / upper rows, 2 / 3 the left /
// right columns. Compiled with CODES, the step before it: one invocation per tile
// works out how each pass lists the tile (in parallel, from the flags around it).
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
// how each pass lists each tile (see code()), written by the CODES step
layout(std430, binding = 4) buffer Codes {
    uint codes[];
};
uniform int u_tiles;
uniform int u_tiles_x;
uniform int u_reach;
uniform int u_strips;
shared uvec3 sums[GROUP];  // entries of (A, horizontal, vertical)

// bit 0: masked; bits 1-2 the horizontal pass, 3-4 the vertical one: 0 not
// listed, 1 whole, 2 / 3 the low / high half
uint code(uint i, uint w, uint h) {
    uint c = flags[i];
#if LISTS == 3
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
    c |= (h_whole ? 1u : h_lo ? 2u : h_hi ? 3u : 0u) << 1u;
    c |= (v_whole ? 1u : v_lo ? 2u : v_hi ? 3u : 0u) << 3u;
#endif
    return c;
}

// entries a pass's code (0-3) gives: none, two halves, one half
uint halves(uint k) {
    return k == 0u ? 0u : k == 1u ? 2u : 1u;
}

#ifdef CODES
// step 2a, in parallel: how each pass lists each tile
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
    uint per = (n + uint(GROUP) - 1u) / uint(GROUP);
    uint start = min(t * per, n);
    uint end = min(start + per, n);
    uvec3 c = uvec3(0u);
    for (uint i = start; i < end; ++i) {
#if LISTS == 3
        uint k = codes[i];
        c += uvec3(k & 1u, halves((k >> 1u) & 3u), halves((k >> 3u) & 3u));
#else
        c.x += flags[i];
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
        uint kh = (k >> 1u) & 3u;
        if (kh == 1u) {  // whole: its lower and upper rows
            h_halves[slot.y++] = id;
            h_halves[slot.y++] = id | 1u << 14u;
        } else if (kh != 0u) {  // its left (2) or right (3) columns
            h_halves[slot.y++] = id | kh << 14u;
        }
        uint kv = (k >> 3u) & 3u;
        if (kv == 1u) {
            v_halves[slot.z++] = id;
            v_halves[slot.z++] = id | 1u << 14u;
        } else if (kv != 0u) {  // its lower (0) or upper (1) rows
            v_halves[slot.z++] = id | (kv - 2u) << 14u;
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
