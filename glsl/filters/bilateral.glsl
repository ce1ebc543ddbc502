// Separable bilateral filter in CIELab (Winnemoeller, Olsen and Gooch 2006,
// "Real-Time Video Abstraction"). Pass 0 converts to Lab once per pixel
// (first iteration only: `encodes_once` in the registry); per iteration
// pass 1 filters along x, pass 2 along y, and the last iteration's pass 2
// converts back, so the iterations run in Lab as the paper's do. A tap's
// weight is its distance's Gaussian (sigma_d, pixels, radius
// ceil(2 sigma_d) <= 12) times its Lab difference's (sigma_r, Lab units).
#define NPR_SAMPLE
#include "../include/color.glsl"

vec4 filter_sample(ivec2 p) {
    // Pass 0; passes 1 and 2 are the separable kernel below.
    return npr_lab_encode(npr_rgb_to_lab(src_at(p).rgb));
}

#define NPR_SEPARABLE
// exp(kd i^2) by recurrence: g(i + 1) = g(i) exp(kd (2 i + 1)).
struct SepKernel {
    float g;
    float step;
    float grow;
    float kr;
};
struct SepAcc {
    vec3 lc;
    vec3 sum;
    float wsum;
};

int sep_dir() {
    return NPR_SUBPASS;
}

// ceil(2 sigma_d), at most 12 (the registry's `radius`).
int sep_radius() {
    return NPR_RADIUS;
}

SepKernel sep_kernel() {
    float sd = P(0);
    float sr = P(1);
    float kd = -0.5 / (sd * sd);
    return SepKernel(1.0, exp(kd), exp(2.0 * kd), -0.5 / (sr * sr));
}

void sep_next(inout SepKernel k) {
    k.g *= k.step;
    k.step *= k.grow;
}

// Each pixel's Lab decoded once, not once per tap.
#define NPR_SEP_LOAD
vec4 sep_load(vec4 v) {
    return vec4(npr_lab_decode(v), 0.0);
}

// The same from a packed pixel, in both passes (mask 3; packed buffers are
// 8-bit, exact8): L's 16 bits and a, b straight from its bytes, not
// through 8-bit floats.
#define NPR_SEP_LOAD_WORD 3
vec4 sep_load_word(uint w) {
    return vec4(npr_word16(w) * 100.0, float((w >> 16u) & 0xFFu) - 128.0, float(w >> 24u) - 128.0,
                0.0);
}

SepAcc sep_begin(ivec2 p, vec4 centre) {
    return SepAcc(centre.xyz, centre.xyz, 1.0);
}

void sep_pair(inout SepAcc acc, SepKernel k, vec4 lo, vec4 hi) {
    vec3 a = lo.xyz;
    vec3 b = hi.xyz;
    vec3 da = a - acc.lc;
    vec3 db = b - acc.lc;
    float wa = k.g * exp(k.kr * dot(da, da));
    float wb = k.g * exp(k.kr * dot(db, db));
    acc.sum += wa * a + wb * b;
    acc.wsum += wa + wb;
}

vec4 sep_end(ivec2 p, SepAcc acc, SepKernel k) {
    vec3 lab = acc.sum / acc.wsum;
    if (NPR_SUBPASS == 1 || NPR_HANDS_ON != 0) {
        return npr_lab_encode(lab);
    }
    // The step's alpha: orig_at is copied at pass 0, which runs once.
    return vec4(npr_lab_to_rgb(lab), orig_at(p).a);
}
