// Extended difference of Gaussians (Winnemoeller, Kyprianidis and Olsen
// 2012): on Lab lightness L/100, S = (1 + tau) G_sigma - tau G_{k sigma};
// ink T = 1 where S >= epsilon, else 1 + tanh(phi (S - epsilon)). Drawn as
// ink over the step's input, white or paper, like the thesis' Sobel.
// dog.glsl is the 2006 form, S = G_sigma - tau G_{k sigma}. Per iteration:
// pass 0 computes the lightness once per pixel, pass 1 blurs it along x at
// both sigmas, pass 2 along y and inks; with 8-bit targets every value in
// between keeps 16 bits (byte pairs). Radius ceil(3 k sigma) <= 16.
#define NPR_SAMPLE
#include "../include/color.glsl"

// Pass 1 reads the lightness, pass 2 the two x blurs.
vec2 fetch_pair(ivec2 q) {
    vec4 e = src_at(q);
    if (pc.subpass == 1) {
        float l = pc.exact8 != 0 ? npr_decode16(e.rg) : e.r;
        return vec2(l);
    }
    return pc.exact8 != 0 ? vec2(npr_decode16(e.rg), npr_decode16(e.ba)) : e.rg;
}

vec4 filter_sample(ivec2 p) {
    if (pc.subpass == 0) {
        float l = npr_lightness(src_at(p).rgb) * 0.01;
        return pc.exact8 != 0 ? vec4(npr_encode16(l), 0.0, 0.0) : vec4(l, 0.0, 0.0, 1.0);
    }
    float sigma = P(0);
    float k = P(1);
    int r = min(int(ceil(3.0 * k * sigma)), 16);
    vec2 kk = vec2(-0.5 / (sigma * sigma), -0.5 / (k * k * sigma * sigma));
    ivec2 dir = pc.subpass == 1 ? ivec2(1, 0) : ivec2(0, 1);
    // Both Gaussians unnormalized, by recurrence: exp(k i^2) =
    // exp(k (i - 1)^2) exp(k (2 i - 1)); taps -i and +i together.
    vec2 sum = fetch_pair(p);
    vec2 wsum = vec2(1.0);
    vec2 g = vec2(1.0);
    vec2 step = exp(kk);
    vec2 grow = exp(2.0 * kk);
    for (int i = 1; i <= r; i++) {
        g *= step;
        step *= grow;
        sum += g * (fetch_pair(p - dir * i) + fetch_pair(p + dir * i));
        wsum += 2.0 * g;
    }
    vec2 blur = sum / wsum;
    if (pc.subpass == 1) {
        return pc.exact8 != 0 ? vec4(npr_encode16(blur.x), npr_encode16(blur.y))
                              : vec4(blur, 0.0, 1.0);
    }
    float tau = P(2);
    float eps = P(3);
    float phi = P(4);
    int background = int(P(5));
#ifdef NPR_DOG
    float s = blur.x - tau * blur.y;
#else
    float s = (1.0 + tau) * blur.x - tau * blur.y;
#endif
    float ink = s >= eps ? 1.0 : 1.0 + tanh(phi * (s - eps));
    vec4 c = orig_at(p);
    vec3 paper = background == 0 ? c.rgb : (background == 1 ? vec3(1.0) : npr_paper(p));
    return vec4(paper * ink, c.a);
}
