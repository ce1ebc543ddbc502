// Extended difference of Gaussians (Winnemoeller, Kyprianidis and Olsen
// 2012): on Lab lightness L/100, S = (1 + tau) G_sigma - tau G_{k sigma};
// ink T = 1 where S >= epsilon, else 1 + tanh(phi (S - epsilon)). Drawn as
// ink over the step's input, white or paper, like the thesis' Sobel.
// Separable: pass 0 blurs along x at both sigmas and keeps the two results
// (16 bits each, as byte pairs, where intermediates are 8-bit); pass 1
// blurs along y and inks. dog.glsl is the 2006 form, S = G_sigma - tau
// G_{k sigma}. Radius ceil(3 k sigma), at most 16.
#define NPR_SAMPLE
#include "../include/color.glsl"

// [0, 1] in two 8-bit channels (hi, lo), exact through an rgba8 store.
vec2 npr_encode16(float v) {
    float q = floor(clamp(v, 0.0, 1.0) * 65535.0 + 0.5);
    float hi = floor(q * (1.0 / 256.0));
    return vec2(hi, q - hi * 256.0) * (1.0 / 255.0);
}
float npr_decode16(vec2 e) {
    vec2 b = floor(e * 255.0 + 0.5);
    return (b.x * 256.0 + b.y) * (1.0 / 65535.0);
}

vec4 filter_sample(ivec2 p) {
    float sigma = P(0);
    float k = P(1);
    float tau = P(2);
    float eps = P(3);
    float phi = P(4);
    int background = int(P(5));
    int r = min(int(ceil(3.0 * k * sigma)), 16);
    float k1 = -0.5 / (sigma * sigma);
    float k2 = -0.5 / (k * k * sigma * sigma);
    float g1 = 0.0, g2 = 0.0, w1 = 0.0, w2 = 0.0;
    if (pc.subpass == 0) {
        for (int i = -r; i <= r; i++) {
            float l = npr_lightness(src_at(p + ivec2(i, 0)).rgb) * 0.01;
            float a = exp(k1 * float(i * i));
            float b = exp(k2 * float(i * i));
            g1 += a * l;
            w1 += a;
            g2 += b * l;
            w2 += b;
        }
        g1 /= w1;
        g2 /= w2;
        return pc.exact8 != 0 ? vec4(npr_encode16(g1), npr_encode16(g2)) : vec4(g1, g2, 0.0, 1.0);
    }
    for (int i = -r; i <= r; i++) {
        vec4 e = src_at(p + ivec2(0, i));
        vec2 h = pc.exact8 != 0 ? vec2(npr_decode16(e.rg), npr_decode16(e.ba)) : e.rg;
        float a = exp(k1 * float(i * i));
        float b = exp(k2 * float(i * i));
        g1 += a * h.x;
        w1 += a;
        g2 += b * h.y;
        w2 += b;
    }
    g1 /= w1;
    g2 /= w2;
#ifdef NPR_DOG
    float s = g1 - tau * g2;
#else
    float s = (1.0 + tau) * g1 - tau * g2;
#endif
    float ink = s >= eps ? 1.0 : 1.0 + tanh(phi * (s - eps));
    vec4 c = orig_at(p);
    vec3 paper = background == 0 ? c.rgb : (background == 1 ? vec3(1.0) : npr_paper(p));
    return vec4(paper * ink, c.a);
}
