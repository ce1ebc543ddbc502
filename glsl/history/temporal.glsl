// Temporal coherence: a stylized frame is blended with the previous output
// where the chain's input has not changed, and follows the new frame where
// it has. Noise on a still camera flickers ink and bands from frame to frame;
// moving objects must leave no trail.
//
// The change is the 3x3 mean of (input - input history), largest channel:
// a mean of differences cancels sensor noise (a third of its sigma) but not
// a real change. w = strength * (1 - smoothstep(threshold / 2, threshold,
// change)) is the history's weight; the output and the input history both
// become mix(new, history, w), so where w stays high the pair is a running
// average and a slow drift (exposure) is followed, not frozen.
//
// The input history is read at neighbours, so it is double-buffered by
// frame parity (read one, write the other), and so is the output history.
// Histories keep 16 bits a channel (a running average in 8 bits would stall
// a level or two off) as unorm16 rounded to nearest, in buffers: lavapipe's
// image loads and rgba16f conversions cost more than the blend (223
// instructions a pixel with rgba16f images). Reads fetch R32G32B32A32_UINT
// texels (the chain's input: four packed RGBA8 pixels; a history: two
// pixels of red | green << 16 and blue). lavapipe stores buffer data
// component by component with a bounds check each: temporal64.comp (where
// the device has 64-bit integers) stores a pixel as one 64-bit component,
// 175 -> 135 JIT instructions a pixel; temporal.comp stores uvec4s of two.
// Rows of both are `stride` pixels, a multiple of SW, so an invocation's
// pixels start a texel.
// One invocation does SW x SH pixels: each row of (SW + 2) differences is
// loaded and decoded once for the three 3x3 sums that use it.
layout(local_size_x = 16, local_size_y = 4) in;
const int SW = 8;
const int SH = 4;

layout(rgba8, binding = 0) uniform image2D picture;
layout(binding = 1) uniform usamplerBuffer chain_input;
layout(binding = 2) uniform usamplerBuffer input_history;
#ifdef NPR_INT64
#define HISTORY_WORD u64vec4
#else
#define HISTORY_WORD uvec4
#endif
// Four history pixels an element with 64 bits, two without.
layout(std430, binding = 3) writeonly buffer InputHistoryNext {
    HISTORY_WORD input_history_next[];
};
layout(binding = 4) uniform usamplerBuffer output_history;
layout(std430, binding = 5) writeonly buffer OutputHistoryNext {
    HISTORY_WORD output_history_next[];
};

layout(push_constant) uniform Params {
    ivec2 size;
    // Pixels a row in the chain's input and the histories.
    int stride;
    // 0 on the first frame (and after a resize): no history yet.
    int primed;
    float strength;
    float threshold;
    // The first row of this dispatch's band: the history stores' buffer
    // ranges start there (temporal.rs band_rows).
    int band_y0;
} pc;

// Signed conversions both ways: float-to-unsigned is slow on x86.
uvec2 pack16(vec3 c) {
    ivec3 q = ivec3(c * 65535.0 + 0.5);
    return uvec2(uint(q.r) | (uint(q.g) << 16u), uint(q.b));
}

vec3 unpack16(uvec2 w) {
    return vec3(ivec3(int(w.x & 0xFFFFu), int(w.x >> 16u), int(w.y))) * (1.0 / 65535.0);
}

vec3 unpack_rgb8(uint v) {
    return vec3(ivec3((uvec3(v) >> uvec3(0u, 8u, 16u)) & 0xFFu)) * (1.0 / 255.0);
}

// Pixels x0 - 1 .. x0 + SW of row y, clamped to the image: the chain's
// input in `c`, the input history in `h`.
void load_rows(int x0, int y, out vec3 c[SW + 2], out vec3 h[SW + 2]) {
    int row = y * pc.stride;
    int last = row + pc.stride - 1;
    int ci = (row + x0) / 4;
    uvec4 cl = texelFetch(chain_input, max(ci - 1, row / 4));
    uvec4 cr = texelFetch(chain_input, min(ci + SW / 4, last / 4));
    c[0] = unpack_rgb8(cl.w);
    c[SW + 1] = unpack_rgb8(cr.x);
    [[unroll]] for (int k = 0; k < SW / 4; k++) {
        uvec4 t = texelFetch(chain_input, ci + k);
        c[1 + 4 * k] = unpack_rgb8(t.x);
        c[2 + 4 * k] = unpack_rgb8(t.y);
        c[3 + 4 * k] = unpack_rgb8(t.z);
        c[4 + 4 * k] = unpack_rgb8(t.w);
    }
    int hi = (row + x0) / 2;
    uvec4 hl = texelFetch(input_history, max(hi - 1, row / 2));
    uvec4 hr = texelFetch(input_history, min(hi + SW / 2, last / 2));
    h[0] = unpack16(hl.zw);
    h[SW + 1] = unpack16(hr.xy);
    [[unroll]] for (int k = 0; k < SW / 2; k++) {
        uvec4 t = texelFetch(input_history, hi + k);
        h[1 + 2 * k] = unpack16(t.xy);
        h[2 + 2 * k] = unpack16(t.zw);
    }
    // Clamp at the edges: pixel 0 stands for -1, the last for those past it.
    if (x0 == 0) {
        c[0] = c[1];
        h[0] = h[1];
    }
    [[unroll]] for (int i = 1; i < SW + 2; i++) {
        if (x0 - 1 + i > pc.size.x - 1) {
            c[i] = c[i - 1];
            h[i] = h[i - 1];
        }
    }
}

// History pixels a stored element, and element k of SW pixels.
#ifdef NPR_INT64
const int PER_WORD = 4;
u64vec4 history_word(vec3 v[SW], int k) {
    return u64vec4(packUint2x32(pack16(v[4 * k])), packUint2x32(pack16(v[4 * k + 1])),
                   packUint2x32(pack16(v[4 * k + 2])), packUint2x32(pack16(v[4 * k + 3])));
}
#else
const int PER_WORD = 2;
uvec4 history_word(vec3 v[SW], int k) {
    return uvec4(pack16(v[2 * k]), pack16(v[2 * k + 1]));
}
#endif

// Stores SW history pixels of row y from x0.
void store_input_history(int x0, int y, vec3 v[SW]) {
    int base = ((y - pc.band_y0) * pc.stride + x0) / PER_WORD;
    [[unroll]] for (int k = 0; k < SW / PER_WORD; k++) {
        input_history_next[base + k] = history_word(v, k);
    }
}

void store_output_history(int x0, int y, vec3 v[SW]) {
    int base = ((y - pc.band_y0) * pc.stride + x0) / PER_WORD;
    [[unroll]] for (int k = 0; k < SW / PER_WORD; k++) {
        output_history_next[base + k] = history_word(v, k);
    }
}

void main() {
    ivec2 o = ivec2(gl_GlobalInvocationID.xy) * ivec2(SW, SH) + ivec2(0, pc.band_y0);
    if (o.x >= pc.size.x || o.y >= pc.size.y) {
        return;
    }
    vec3 c[SW + 2];
    vec3 h[SW + 2];
    if (pc.primed == 0) {
        [[unroll]] for (int r = 0; r < SH; r++) {
            int y = o.y + r;
            if (y < pc.size.y) {
                load_rows(o.x, y, c, h);
                vec3 seen[SW];
                vec3 now[SW];
                [[unroll]] for (int k = 0; k < SW; k++) {
                    seen[k] = c[k + 1];
                    now[k] = imageLoad(picture, ivec2(min(o.x + k, pc.size.x - 1), y)).rgb;
                }
                store_input_history(o.x, y, seen);
                store_output_history(o.x, y, now);
            }
        }
        return;
    }
    // A window of three rows slides down the invocation's SH: the column
    // sums of (input - history) over rows y - 1 .. y + 1 (clamped), then
    // three of them along x; the CPU reference adds in the same order.
    vec3 above[SW + 2];
    vec3 centre[SW + 2];
    vec3 seen[SW];
    vec3 hist[SW];
    load_rows(o.x, max(o.y - 1, 0), c, h);
    [[unroll]] for (int i = 0; i < SW + 2; i++) {
        above[i] = c[i] - h[i];
    }
    load_rows(o.x, o.y, c, h);
    [[unroll]] for (int i = 0; i < SW + 2; i++) {
        centre[i] = c[i] - h[i];
    }
    [[unroll]] for (int k = 0; k < SW; k++) {
        seen[k] = c[k + 1];
        hist[k] = h[k + 1];
    }
    [[unroll]] for (int r = 0; r < SH; r++) {
        int y = o.y + r;
        load_rows(o.x, min(y + 1, pc.size.y - 1), c, h);
        vec3 column[SW + 2];
        [[unroll]] for (int i = 0; i < SW + 2; i++) {
            vec3 below = c[i] - h[i];
            column[i] = above[i] + centre[i] + below;
            above[i] = centre[i];
            centre[i] = below;
        }
        if (y < pc.size.y) {
            vec3 kept[SW];
            int ob = (y * pc.stride + o.x) / 2;
            [[unroll]] for (int k = 0; k < SW / 2; k++) {
                uvec4 t = texelFetch(output_history, ob + k);
                kept[2 * k] = unpack16(t.xy);
                kept[2 * k + 1] = unpack16(t.zw);
            }
            vec3 out_rgb[SW];
            vec3 next_input[SW];
            [[unroll]] for (int k = 0; k < SW; k++) {
                vec3 d = abs(column[k] + column[k + 1] + column[k + 2]) * (1.0 / 9.0);
                float change = max(d.r, max(d.g, d.b));
                float w = pc.strength * (1.0 - smoothstep(0.5 * pc.threshold, pc.threshold, change));
                ivec2 p = ivec2(o.x + k, y);
                vec4 now = imageLoad(picture, ivec2(min(p.x, pc.size.x - 1), y));
                out_rgb[k] = mix(now.rgb, kept[k], w);
                next_input[k] = mix(seen[k], hist[k], w);
                if (p.x < pc.size.x) {
                    imageStore(picture, p, vec4(out_rgb[k], now.a));
                }
            }
            store_output_history(o.x, y, out_rgb);
            store_input_history(o.x, y, next_input);
        }
        // The next row's centre: the row just loaded.
        [[unroll]] for (int k = 0; k < SW; k++) {
            seen[k] = c[k + 1];
            hist[k] = h[k + 1];
        }
    }
}
