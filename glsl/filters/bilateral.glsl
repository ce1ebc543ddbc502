// Separable bilateral filter in CIELab (Winnemoeller, Olsen and Gooch 2006,
// "Real-Time Video Abstraction"): pass 0 along x, pass 1 along y, each
// weighting a tap by its distance (sigma_d, pixels) and by its Lab colour
// difference from the centre (sigma_r, Lab units); the weighted mean is
// taken in Lab. Radius ceil(2 sigma_d), at most 12.
#define NPR_SAMPLE
#include "../include/color.glsl"

vec4 filter_sample(ivec2 p) {
    float sd = P(0);
    float sr = P(1);
    int r = min(int(ceil(2.0 * sd)), 12);
    ivec2 dir = pc.subpass == 0 ? ivec2(1, 0) : ivec2(0, 1);
    vec4 c = src_at(p);
    vec3 lc = npr_rgb_to_lab(c.rgb);
    float kd = -0.5 / (sd * sd);
    float kr = -0.5 / (sr * sr);
    vec3 sum = vec3(0.0);
    float wsum = 0.0;
    for (int i = -r; i <= r; i++) {
        vec3 ls = npr_rgb_to_lab(src_at(p + dir * i).rgb);
        vec3 d = ls - lc;
        float w = exp(kd * float(i * i) + kr * dot(d, d));
        sum += w * ls;
        wsum += w;
    }
    return vec4(npr_lab_to_rgb(sum / wsum), c.a);
}
