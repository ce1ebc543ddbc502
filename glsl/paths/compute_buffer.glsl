// One filter pass per dispatch, 8x16 pixels per invocation (see
// include/buffer_io.glsl).
#include "../include/buffer_io.glsl"
#ifdef NPR_SAMPLE
// The step's input (sampling filters that declare `original`).
layout(set = 0, binding = 2) uniform usamplerBuffer orig;
vec4 packed_at(usamplerBuffer b, ivec2 q) {
    q = clamp(q, ivec2(0), pc.size - 1);
    int i = q.y * pc.stride + q.x;
    return npr_unpack(texelFetch(b, i >> 2)[i & 3]);
}
vec4 src_at(ivec2 q) { return packed_at(src, q); }
vec4 orig_at(ivec2 q) { return packed_at(orig, q); }
#include "../include/separable.glsl"

#ifdef NPR_SEPARABLE
// Pixels x .. x + BW - 1 of row y (in the image). A run inside the row
// takes BW / 4 + 1 fetches: rows start on whole texels (the stride is a
// multiple of 8), so the run's offset in its first texel is x & 3, the same
// in every lane of a row of invocations, and picking the words is a select.
// A run over the row's ends clamps pixel by pixel.
void load_run(int x, int y, out vec4 v[BW]) {
    if (x >= 0 && x + BW - 1 <= pc.size.x - 1) {
        int t = (y * pc.stride + x) >> 2;
        int s = x & 3;
        uint w[BW + 4];
        [[unroll]] for (int k = 0; k <= BW / 4; k++) {
            // The last texel holds nothing of the run when s == 0 and may
            // lie past the buffer's end: fetch a valid one instead.
            uvec4 q = texelFetch(src, min(t + k, textureSize(src) - 1));
            w[4 * k] = q.x;
            w[4 * k + 1] = q.y;
            w[4 * k + 2] = q.z;
            w[4 * k + 3] = q.w;
        }
        [[unroll]] for (int k = 0; k < BW; k++) {
            uint a = s == 0 ? w[k] : (s == 1 ? w[k + 1] : (s == 2 ? w[k + 2] : w[k + 3]));
            v[k] = npr_unpack(a);
        }
    } else {
        [[unroll]] for (int k = 0; k < BW; k++) {
            v[k] = src_at(ivec2(x + k, y));
        }
    }
}

// The pixels x0 .. x0 + BW - 1 of row y, x0 a multiple of BW: two fetches.
// The padding right of the image comes along unclamped; it only reaches
// padding pixels of the output (a pass along y), which nothing reads.
void load_cols(int x0, int y, out vec4 v[BW]) {
    int t = (y * pc.stride + x0) >> 2;
    [[unroll]] for (int k = 0; k < BW / 4; k++) {
        uvec4 q = texelFetch(src, t + k);
        v[4 * k] = npr_unpack(q.x);
        v[4 * k + 1] = npr_unpack(q.y);
        v[4 * k + 2] = npr_unpack(q.z);
        v[4 * k + 3] = npr_unpack(q.w);
    }
}

// A 1-D pass: per row, the taps of its BW pixels from runs of BW pixels
// (a run along x shifted by the tap, or the row the tap lies on along y).
void sep_block(ivec2 o, int d) {
    int r = sep_radius();
    int last = pc.size.y - 1;
    for (int j = 0; j < BH; j++) {
        int y = o.y + j;
        int yc = min(y, last);
        vec4 c[BW];
        load_cols(o.x, yc, c);
        SepAcc a[BW];
        [[unroll]] for (int k = 0; k < BW; k++) {
            a[k] = sep_begin(ivec2(o.x + k, y), c[k]);
        }
        SepKernel kn = sep_kernel();
        for (int i = 1; i <= r; i++) {
            sep_next(kn);
            vec4 lo[BW];
            vec4 hi[BW];
            if (d == 1) {
                load_run(o.x - i, yc, lo);
                load_run(o.x + i, yc, hi);
            } else {
                load_cols(o.x, clamp(y - i, 0, last), lo);
                load_cols(o.x, min(y + i, last), hi);
            }
            [[unroll]] for (int k = 0; k < BW; k++) {
                sep_pair(a[k], kn, lo[k], hi[k]);
            }
        }
        vec4 out_row[BW];
        [[unroll]] for (int k = 0; k < BW; k++) {
            out_row[k] = sep_end(ivec2(o.x + k, y), a[k], kn);
        }
        store_row(o.x, y, out_row);
    }
}
#endif

// A sampling filter: BW pixels of BH rows per invocation, one store per row.
void main() {
    ivec2 o = ivec2(gl_GlobalInvocationID.xy) * ivec2(BW, BH);
#ifdef NPR_SEPARABLE
    int d = sep_dir();
    if (d != 0) {
        sep_block(o, d);
        return;
    }
#endif
    for (int j = 0; j < BH; j++) {
        vec4 out_row[BW];
        [[unroll]] for (int i = 0; i < BW; i++) {
            out_row[i] = filter_sample(ivec2(o.x + i, o.y + j));
        }
        // Padding pixels are written but never read (loads clamp to size).
        store_row(o.x, o.y + j, out_row);
    }
}
#else
#define SOURCE_ROW load_row
// Image rows need no set-up and clamp at the top on their own.
#define SOURCE_BEGIN(x0, y)
#define SOURCE_TOP(y0, above, mid)
#include "../include/buffer_block.glsl"

void main() {
    filter_block();
}
#endif
