// One filter pass per dispatch, 8x16 pixels per invocation (see
// include/buffer_io.glsl).
#include "../include/buffer_io.glsl"
#ifdef NPR_SAMPLE
// The pass's input and the step's input (sampling filters that declare
// `original`) as views of a pixel per texel (R32_UINT): a lane fetching
// one pixel loads one word. Fetching its four-pixel texel (binding 0's
// view) and picking one took kuwahara 12% more instructions and 1.3x the
// time at 640x480.
layout(set = 0, binding = 2) uniform usamplerBuffer src_px;
layout(set = 0, binding = 3) uniform usamplerBuffer orig_px;
vec4 packed_at(usamplerBuffer b, ivec2 q) {
    q = clamp(q, ivec2(0), pc.size - 1);
    return npr_unpack(texelFetch(b, q.y * pc.stride + q.x).x);
}
vec4 src_at(ivec2 q) { return packed_at(src_px, q); }
vec4 orig_at(ivec2 q) { return packed_at(orig_px, q); }
#include "../include/separable.glsl"

#ifdef NPR_SEPARABLE
// A pixel of the pass's input from its packed word: the filter's
// sep_load_word in the passes its NPR_SEP_LOAD_WORD mask names (1: along
// x, 2: along y), else sep_load of the unpacked floats.
#ifndef NPR_SEP_LOAD_WORD
#define NPR_SEP_LOAD_WORD 0
#endif
#if (NPR_SEP_LOAD_WORD & 1) != 0
vec4 sep_word_x(uint w) { return sep_load_word(w); }
#else
vec4 sep_word_x(uint w) { return sep_load(npr_unpack(w)); }
#endif
#if (NPR_SEP_LOAD_WORD & 2) != 0
vec4 sep_word_y(uint w) { return sep_load_word(w); }
#else
vec4 sep_word_y(uint w) { return sep_load(npr_unpack(w)); }
#endif
// The pixels x0 .. x0 + BW - 1 of row y, x0 a multiple of BW: two fetches.
// The padding right of the image comes along unclamped; it only reaches
// padding pixels of the output (a pass along y), which nothing reads.
void load_cols(int x0, int y, out uint v[BW]) {
    int t = (y * pc.stride + x0) >> 2;
    [[unroll]] for (int k = 0; k < BW / 4; k++) {
        uvec4 q = texelFetch(src, t + k);
        v[4 * k] = q.x;
        v[4 * k + 1] = q.y;
        v[4 * k + 2] = q.z;
        v[4 * k + 3] = q.w;
    }
}

uint word_at(ivec2 q) {
    q = clamp(q, ivec2(0), pc.size - 1);
    return texelFetch(src_px, q.y * pc.stride + q.x).x;
}

// A 1-D pass along x: per row, the taps at -i and +i of its BW pixels are
// two runs of BW pixels that slide one pixel outwards a tap, so a tap
// loads two pixels. Loading both runs anew took 2.1x (dog) and 1.7x
// (bilateral) the instructions. The radius is a pipeline constant
// (NPR_RADIUS) and the taps unrolled, so the runs slide by renaming
// registers: as a loop the slide copied both runs every tap. Unrolled to a
// maximum radius with an early exit instead, the bilateral's x pass took
// 1.34x the instructions of the loop.
// Tap i of a row: both runs slide one pixel outwards.
void sep_tap_x(int i, int x0, int yc, inout SepKernel kn, inout vec4 lo[BW], inout vec4 hi[BW],
               inout SepAcc a[BW]) {
    sep_next(kn);
    [[unroll]] for (int k = BW - 1; k > 0; k--) {
        lo[k] = lo[k - 1];
    }
    lo[0] = sep_word_x(word_at(ivec2(x0 - i, yc)));
    [[unroll]] for (int k = 0; k < BW - 1; k++) {
        hi[k] = hi[k + 1];
    }
    hi[BW - 1] = sep_word_x(word_at(ivec2(x0 + BW - 1 + i, yc)));
    [[unroll]] for (int k = 0; k < BW; k++) {
        sep_pair(a[k], kn, lo[k], hi[k]);
    }
}

void sep_block_x(ivec2 o) {
    int r = sep_radius();
    int last = pc.size.y - 1;
    for (int j = 0; j < BH; j++) {
        int y = o.y + j;
        int yc = min(y, last);
        uint w[BW];
        load_cols(o.x, yc, w);
        // Past the row's end the runs must hold its last pixel (they
        // become the taps of the pixels before it), not the padding.
        [[unroll]] for (int k = 1; k < BW; k++) {
            if (o.x + k > pc.size.x - 1) {
                w[k] = w[k - 1];
            }
        }
        SepAcc a[BW];
        vec4 c[BW];
        [[unroll]] for (int k = 0; k < BW; k++) {
            c[k] = sep_word_x(w[k]);
            a[k] = sep_begin(ivec2(o.x + k, y), c[k]);
        }
        SepKernel kn = sep_kernel();
        vec4 lo[BW] = c;
        vec4 hi[BW] = c;
        // A declared radius unrolls; otherwise (xdog, user filters) a loop.
        if (NPR_RADIUS > 0) {
            [[unroll]] for (int i = 1; i <= NPR_RADIUS; i++) {
                sep_tap_x(i, o.x, yc, kn, lo, hi, a);
            }
        } else {
            for (int i = 1; i <= r; i++) {
                sep_tap_x(i, o.x, yc, kn, lo, hi, a);
            }
        }
        vec4 out_row[BW];
        [[unroll]] for (int k = 0; k < BW; k++) {
            out_row[k] = sep_end(ivec2(o.x + k, y), a[k], kn);
        }
        store_row(o.x, y, out_row);
    }
}

// Along y: per row, the rows at -i and +i (two rows at a time, sharing
// half the loads, took more instructions: twice the sums in registers).
void sep_tap_y(int i, int x0, int y, inout SepKernel kn, inout SepAcc a[BW]) {
    int last = pc.size.y - 1;
    sep_next(kn);
    uint lo[BW];
    uint hi[BW];
    load_cols(x0, clamp(y - i, 0, last), lo);
    load_cols(x0, min(y + i, last), hi);
    [[unroll]] for (int k = 0; k < BW; k++) {
        sep_pair(a[k], kn, sep_word_y(lo[k]), sep_word_y(hi[k]));
    }
}

void sep_block_y(ivec2 o) {
    int r = sep_radius();
    int last = pc.size.y - 1;
    for (int j = 0; j < BH; j++) {
        int y = o.y + j;
        uint c[BW];
        load_cols(o.x, min(y, last), c);
        SepAcc a[BW];
        [[unroll]] for (int k = 0; k < BW; k++) {
            a[k] = sep_begin(ivec2(o.x + k, y), sep_word_y(c[k]));
        }
        SepKernel kn = sep_kernel();
        if (NPR_RADIUS > 0) {
            [[unroll]] for (int i = 1; i <= NPR_RADIUS; i++) {
                sep_tap_y(i, o.x, y, kn, a);
            }
        } else {
            for (int i = 1; i <= r; i++) {
                sep_tap_y(i, o.x, y, kn, a);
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
    if (d == 1) {
        sep_block_x(o);
        return;
    }
    if (d == 2) {
        sep_block_y(o);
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
#elif defined(NPR_POINTWISE)
// A pointwise body reads only its own pixel: there is no window to slide,
// so the rows are a loop, not unrolled. Unrolled over 16 rows, quantize's
// Lab conversions took spirv-opt 17 s and lavapipe 2.8 s to compile.
void main() {
    ivec2 o = ivec2(gl_GlobalInvocationID.xy) * ivec2(BW, BH);
    for (int j = 0; j < BH; j++) {
        // Padding rows below the image read its last row; padding pixels
        // right of it are written but never read.
        int y = min(o.y + j, pc.size.y - 1);
        int t = (y * pc.stride + o.x) >> 2;
        vec4 out_row[BW];
        [[unroll]] for (int k = 0; k < BW / 4; k++) {
            uvec4 q = texelFetch(src, t + k);
            [[unroll]] for (int i = 0; i < 4; i++) {
                vec4 c = npr_unpack(q[i]);
                out_row[4 * k + i] = filter_pixel(ivec2(o.x + 4 * k + i, o.y + j), c, c, c, c, c, c, c, c, c);
            }
        }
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
