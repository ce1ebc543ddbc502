// Soft luminance quantization (Winnemoeller, Olsen and Gooch 2006): Lab
// lightness snaps to the centre of one of `bins` equal bins, with a tanh
// step of sharpness phi_q (per Lab unit) at each bin boundary; a and b stay.
#include "../include/color.glsl"
// Reads only its own pixel (c): never fused.
#define NPR_POINTWISE

vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,
                  vec4 bl, vec4 b, vec4 br) {
    float bins = P(0);
    float phi = P(1);
    vec3 lab = npr_rgb_to_lab(c.rgb);
    float dq = 100.0 / bins;
    float nearest = floor(lab.x / dq + 0.5) * dq;
    lab.x = nearest + 0.5 * dq * tanh(phi * (lab.x - nearest));
    return vec4(npr_lab_to_rgb(lab), c.a);
}
