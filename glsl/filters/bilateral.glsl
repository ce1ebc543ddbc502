// Separable bilateral filter in CIELab (Winnemoeller, Olsen and Gooch 2006,
// "Real-Time Video Abstraction"). Per iteration: pass 0 converts to Lab
// once per pixel, pass 1 filters along x, pass 2 along y and converts
// back. A tap's weight is its distance's Gaussian (sigma_d, pixels, radius
// ceil(2 sigma_d) <= 12) times its Lab difference's (sigma_r, Lab units).
#define NPR_SAMPLE
#include "../include/color.glsl"

vec4 filter_sample(ivec2 p) {
    if (pc.subpass == 0) {
        return npr_lab_encode(npr_rgb_to_lab(src_at(p).rgb));
    }
    float sd = P(0);
    float sr = P(1);
    int r = min(int(ceil(2.0 * sd)), 12);
    ivec2 dir = pc.subpass == 1 ? ivec2(1, 0) : ivec2(0, 1);
    vec3 lc = npr_lab_decode(src_at(p));
    float kd = -0.5 / (sd * sd);
    float kr = -0.5 / (sr * sr);
    vec3 sum = lc;
    float wsum = 1.0;
    // exp(kd i^2) by recurrence: g(i + 1) = g(i) exp(kd (2 i + 1)).
    float g = 1.0;
    float step = exp(kd);
    float grow = exp(2.0 * kd);
    for (int i = 1; i <= r; i++) {
        g *= step;
        step *= grow;
        vec3 a = npr_lab_decode(src_at(p - dir * i));
        vec3 b = npr_lab_decode(src_at(p + dir * i));
        vec3 da = a - lc;
        vec3 db = b - lc;
        float wa = g * exp(kr * dot(da, da));
        float wb = g * exp(kr * dot(db, db));
        sum += wa * a + wb * b;
        wsum += wa + wb;
    }
    vec3 lab = sum / wsum;
    if (pc.subpass == 1) {
        return npr_lab_encode(lab);
    }
    return vec4(npr_lab_to_rgb(lab), orig_at(p).a);
}
