// What every filter body may use. A filter is one function:
//   vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr,
//                              vec4 l,  vec4 c, vec4 r,
//                              vec4 bl, vec4 b, vec4 br)
// p is the pixel (row 0 at the top), the nine values its 3x3 neighbourhood as
// seen on screen (t is the row above), borders already clamped. Parameters
// arrive as floats P(0)..P(15), in the order the filter declares them in
// src/filters/registry.rs. One body serves every path (compute on images,
// compute on packed buffers, full-screen fragment). A body that reads only
// c says so with `#define NPR_POINTWISE` (and `pointwise` in the registry):
// its iterations then run as single passes, never fused in pairs.

// A filter with a larger footprint, or several passes per iteration, uses
// the sampling API instead: it starts with `#define NPR_SAMPLE` and defines
//   vec4 filter_sample(ivec2 p)
// reading any pixel of its input with src_at(q) (clamped to the image),
// the step's input of this iteration with orig_at(q) when it declares
// `original` in the registry, and its pass within the iteration as
// pc.subpass (0 .. subpasses - 1: separable filters run x, then y). Each
// pass has its own pipeline with the specialization constant NPR_SUBPASS
// set to it: branch on NPR_SUBPASS and the other passes' code is folded
// away (on lavapipe a pass otherwise pays for the registers of them all).
// Likewise a filter whose registry entry names a choice parameter as
// `variant_by` sees that option's index as NPR_VARIANT (one pipeline per
// option in use): branch on it, not on P(), to keep other modes' code out.
//
// Its 1-D passes (a kernel along x or y, taps -i and +i taken in pairs)
// are better declared than sampled: with `#define NPR_SEPARABLE` the
// filter also defines
//   int sep_dir()      1: this pass runs along x, 2: along y, 0: it is
//                      filter_sample's (uniform: from pc and P only)
//   int sep_radius()   taps on each side (uniform); a built-in may return
//                      NPR_RADIUS, which its registry entry's `radius`
//                      computes, so the paths unroll the tap loops
//   struct SepKernel   what the taps share (weights, by recurrence)
//   struct SepAcc      a pixel's sums
//   SepKernel sep_kernel()                  before tap 1
//   void sep_next(inout SepKernel k)        on to tap i (i = 1 .. radius)
//   vec4 sep_load(vec4 v)   optional (#define NPR_SEP_LOAD): a pixel of
//                      the pass's input as sep_begin and sep_pair take it
//                      (decoded), once per pixel loaded, not per tap
//   vec4 sep_load_word(uint w)   optional, packed buffers only: the same
//                      from the pixel's packed RGBA8 word (bytes r, g, b, a
//                      from the low end), skipping the 8-bit floats; it
//                      must give sep_load's bits. `#define
//                      NPR_SEP_LOAD_WORD m` names the passes that use it
//                      (m: 1 along x, 2 along y, 3 both)
//   SepAcc sep_begin(ivec2 p, vec4 centre)
//   void sep_pair(inout SepAcc a, SepKernel k, vec4 lo, vec4 hi)
//                      the taps at p - i dir and p + i dir
//   vec4 sep_end(ivec2 p, SepAcc a, SepKernel k)   the pass's output
// and the path runs the taps: on packed buffers it loads each run of a
// row once for all the pixels it serves instead of a fetch per tap and
// pixel (glsl/include/separable.glsl has the pixel-by-pixel form).
//
// A filter whose loops run long (over 511 iterations a pixel) says
// `#define NPR_ROWS n` before its code: the packed-buffer path then gives
// an invocation 8 pixels of n rows, not 16 (buffer_io.glsl: lavapipe ends
// an invocation's loops after 65535 iterations in all).

layout(push_constant) uniform PassParams {
    ivec2 size;    // image size in pixels
    int stride;    // pixels per row in packed buffers (>= size.x)
    int iteration; // 0-based iteration of this step
    int exact8;    // 1 when intermediates are 8-bit (rgba8 precision)
    int subpass;   // pass within the iteration (sampling filters)
    int _pad1;
    int _pad2;
    vec4 p[4];
} pc;

layout(constant_id = 0) const int NPR_SUBPASS = 0;
layout(constant_id = 1) const int NPR_VARIANT = 0;
// A separable filter's taps on each side, from its registry entry (0 where
// it declares none). As a constant the tap loops unroll: on packed buffers
// a row's runs then move by renaming, not by copies (the bilateral's x pass
// took 1.45x fewer instructions), and each radius in use gets a pipeline.
layout(constant_id = 2) const int NPR_RADIUS = 0;
// 1 in the last pass of an iteration that hands its encoding straight on
// to the next (filters that declare `encodes_once`: their pass 0 runs in
// the first iteration only). A constant, not a push-constant branch: with
// both endings compiled in, the bilateral's y pass took 17 more
// instructions a pixel.
layout(constant_id = 3) const int NPR_HANDS_ON = 0;

float P(int i) { return pc.p[i / 4][i % 4]; }

vec4 src_at(ivec2 q);
vec4 orig_at(ivec2 q);
vec3 P3(int i) { return vec3(P(i), P(i + 1), P(i + 2)); }

// The average of n 8-bit values whose sum is `sum`. With 8-bit intermediates
// it is rounded half up in integer steps, so every device (and the CPU
// reference) gets the same byte: a sum of four picks often ends in exactly
// .5, where float rounding would otherwise differ by one and iterated
// filters would amplify it. With rgba16f it is the plain float average.
vec3 npr_average(vec3 sum, float n) {
    if (pc.exact8 != 0) {
        // round_half_up(S / n) for the integer step sum S = sum * 255 in one
        // floor: (S + n/2) / n lies at least 1/(2n) below the next integer,
        // so adding 1/(4n) keeps the floor and outweighs float error (sum *
        // 255 is within 1e-3 of S). n is a constant: 3 operations per channel.
        return floor(sum * (255.0 / n) + (0.5 + 0.25 / n)) * (1.0 / 255.0);
    }
    // A multiply, not a division: both sides are evaluated on SIMD CPUs.
    return sum * (1.0 / n);
}

// Paper texture made by the project: value noise at three scales on a warm
// off-white, a pure function of the pixel so every path and the CPU reference
// agree. Mirrored in src/filters/paper.rs.
uint npr_hash(uvec2 q) {
    uint h = q.x * 374761393u + q.y * 668265263u;
    h = (h ^ (h >> 13u)) * 1274126177u;
    return h ^ (h >> 16u);
}
float npr_lattice(ivec2 c, uint seed) {
    return float(npr_hash(uvec2(c) + uvec2(seed, seed * 7u)) >> 8u) / 16777215.0;
}
float npr_value_noise(ivec2 p, int cell, uint seed) {
    ivec2 c = p / cell;
    vec2 f = vec2(p - c * cell) / float(cell);
    float a = npr_lattice(c, seed);
    float b = npr_lattice(c + ivec2(1, 0), seed);
    float d = npr_lattice(c + ivec2(0, 1), seed);
    float e = npr_lattice(c + ivec2(1, 1), seed);
    float top = a + (b - a) * f.x;
    float bottom = d + (e - d) * f.x;
    return top + (bottom - top) * f.y;
}
vec3 npr_paper(ivec2 p) {
    float n = 0.5 * npr_value_noise(p, 32, 1u) + 0.3 * npr_value_noise(p, 8, 2u)
            + 0.2 * npr_value_noise(p, 2, 3u);
    float shade = 0.86 + 0.14 * n;
    return vec3(0.98, 0.95, 0.88) * shade;
}
