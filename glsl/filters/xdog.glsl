// Extended difference of Gaussians (Winnemoeller, Kyprianidis and Olsen
// 2012): on Lab lightness L/100, S = (1 + tau) G_sigma - tau G_{k sigma};
// ink T = 1 where S >= epsilon, else 1 + tanh(phi (S - epsilon)). Drawn as
// ink over the step's input, white or paper, like the thesis' Sobel.
// dog.glsl is the 2006 form, S = G_sigma - tau G_{k sigma}. Per iteration:
// pass 0 computes the lightness once per pixel, pass 1 blurs it along x at
// both sigmas, pass 2 along y and inks; with 8-bit targets every value in
// between keeps 16 bits (byte pairs). Radius ceil(3 k sigma) <= 16.
//
// With `flow = "tensor"` the lines follow the image's structure (the
// flow-based DoG of Kang, Lee and Chui 2007, as Kyprianidis and Doellner
// 2008 run it on the smoothed structure tensor), in five passes:
// - passes 0-2: the structure tensor of glsl/include/tensor.glsl (sigma_t);
//   pass 2 stores the edge direction phi and the lightness, 16 bits each;
// - pass 3: both Gaussians across the edges (along the gradient, one-pixel
//   steps, lightness sampled bilinearly): S, stored as (S + 4) / 8 at 16
//   bits beside phi;
// - pass 4: S smoothed along the flow (line integral convolution: unit
//   Euler steps along phi, each step's direction from the nearest pixel,
//   turned to continue the previous one; Gaussian weights of sigma_m,
//   2 sigma_m steps each way, stopping at the border), then inked.
#define NPR_SAMPLE
#include "../include/color.glsl"
#include "../include/tensor.glsl"

// NPR_VARIANT is flow + 2 * background (registry: variant_by), so the
// paper's noise is compiled only into the pipelines that draw on paper.
const bool NPR_FLOW = NPR_VARIANT % 2 != 0;

vec4 ink_over(ivec2 p, float s) {
    float eps = P(3);
    float phi = P(4);
    int background = NPR_VARIANT / 2;
    float ink = s >= eps ? 1.0 : 1.0 + tanh(phi * (s - eps));
    vec4 c = orig_at(p);
    vec3 paper = background == 0 ? c.rgb : (background == 1 ? vec3(1.0) : npr_paper(p));
    return vec4(paper * ink, c.a);
}

float dog_response(vec2 blur) {
    float tau = P(2);
#ifdef NPR_DOG
    return blur.x - tau * blur.y;
#else
    return (1.0 + tau) * blur.x - tau * blur.y;
#endif
}

// The zw value of the previous pass at x (pixel centres on integers),
// bilinear; `phi` gets the edge direction of the nearest pixel.
float flow_sample(vec2 x, out float phi) {
    vec2 f0 = floor(x);
    ivec2 i = ivec2(f0);
    vec2 f = x - f0;
    vec4 a = src_at(i);
    vec4 b = src_at(i + ivec2(1, 0));
    vec4 c = src_at(i + ivec2(0, 1));
    vec4 d = src_at(i + ivec2(1, 1));
    vec4 near = f.y < 0.5 ? (f.x < 0.5 ? a : b) : (f.x < 0.5 ? c : d);
    phi = tensor_phi_decode(near.xy);
    float top = npr_decode16(a.zw) + (npr_decode16(b.zw) - npr_decode16(a.zw)) * f.x;
    float bottom = npr_decode16(c.zw) + (npr_decode16(d.zw) - npr_decode16(c.zw)) * f.x;
    return top + (bottom - top) * f.y;
}

vec4 flow_dog(ivec2 p) {
    float sigma_t = P(7);
    if (NPR_SUBPASS < 2) {
        return tensor_passes01(p, sigma_t);
    }
    if (NPR_SUBPASS == 2) {
        float phi = tensor_flow(tensor_smooth(p, ivec2(0, 1), sigma_t)).x;
        float l = npr_lightness(orig_at(p).rgb) * 0.01;
        return vec4(tensor_phi_encode(phi), npr_encode16(l));
    }
    vec4 here = src_at(p);
    float phi0 = tensor_phi_decode(here.xy);
    vec2 t = vec2(cos(phi0), sin(phi0));
    if (NPR_SUBPASS == 3) {
        float sigma = P(0);
        float k = P(1);
        int r = min(int(ceil(3.0 * k * sigma)), 16);
        vec2 kk = vec2(-0.5 / (sigma * sigma), -0.5 / (k * k * sigma * sigma));
        vec2 n = vec2(-t.y, t.x);
        float l0 = npr_decode16(here.zw);
        vec2 sum = vec2(l0);
        vec2 wsum = vec2(1.0);
        float unused;
        for (int i = 1; i <= r; i++) {
            vec2 w = exp(kk * float(i * i));
            float l = flow_sample(vec2(p) - n * float(i), unused)
                    + flow_sample(vec2(p) + n * float(i), unused);
            sum += w * l;
            wsum += 2.0 * w;
        }
        float s = dog_response(sum / wsum);
        return vec4(here.xy, npr_encode16((s + 4.0) * 0.125));
    }
    float sigma_m = P(8);
    int steps = min(int(ceil(2.0 * sigma_m)), 12);
    float km = -0.5 / (sigma_m * sigma_m);
    float sum = npr_decode16(here.zw);
    float wsum = 1.0;
    vec2 last = vec2(pc.size - 1);
    for (int side = 0; side < 2; side++) {
        vec2 v = side == 0 ? t : -t;
        vec2 x = vec2(p);
        for (int i = 1; i <= steps; i++) {
            x += v;
            if (any(lessThan(x, vec2(0.0))) || any(greaterThan(x, last))) {
                break;
            }
            float w = exp(km * float(i * i));
            float phi;
            sum += w * flow_sample(x, phi);
            wsum += w;
            vec2 tn = vec2(cos(phi), sin(phi));
            v = dot(tn, v) < 0.0 ? -tn : tn;
        }
    }
    return ink_over(p, (sum / wsum) * 8.0 - 4.0);
}

vec4 filter_sample(ivec2 p) {
    if (NPR_FLOW) {
        return flow_dog(p);
    }
    // Pass 0; passes 1 and 2 are the separable kernel below.
    float l = npr_lightness(src_at(p).rgb) * 0.01;
    return pc.exact8 != 0 ? vec4(npr_encode16(l), 0.0, 0.0) : vec4(l, 0.0, 0.0, 1.0);
}

// Passes 1 and 2 without flow: both Gaussians at once, unnormalized, by
// recurrence: exp(k i^2) = exp(k (i - 1)^2) exp(k (2 i - 1)).
#define NPR_SEPARABLE
struct SepKernel {
    vec2 g;
    vec2 step;
    vec2 grow;
    vec2 wsum;
};
struct SepAcc {
    vec2 sum;
};

int sep_dir() {
    return NPR_FLOW ? 0 : NPR_SUBPASS;
}

// Not NPR_RADIUS: with the taps unrolled (20% fewer instructions) the
// packed-buffer path's pencil (tau 20) came out one step off the other
// paths in 39 pixels of 640x480, `precise` sums or not; the paths must
// give the same bytes.
int sep_radius() {
    return min(int(ceil(3.0 * P(1) * P(0))), 16);
}

SepKernel sep_kernel() {
    float sigma = P(0);
    float k = P(1);
    vec2 kk = vec2(-0.5 / (sigma * sigma), -0.5 / (k * k * sigma * sigma));
    return SepKernel(vec2(1.0), exp(kk), exp(2.0 * kk), vec2(1.0));
}

void sep_next(inout SepKernel k) {
    k.g *= k.step;
    k.step *= k.grow;
    k.wsum += 2.0 * k.g;
}

// Pass 1 reads the lightness, pass 2 the two x blurs.
vec2 dog_pair(vec4 e) {
    if (NPR_SUBPASS == 1) {
        float l = pc.exact8 != 0 ? npr_decode16(e.rg) : e.r;
        return vec2(l);
    }
    return pc.exact8 != 0 ? vec2(npr_decode16(e.rg), npr_decode16(e.ba)) : e.rg;
}

// Each pixel decoded once, not once per tap.
#define NPR_SEP_LOAD
vec4 sep_load(vec4 v) {
    return vec4(dog_pair(v), 0.0, 0.0);
}

// On packed buffers pass 1 (along x: mask 1) takes the lightness straight
// from a pixel's bytes, not through 8-bit floats. Pass 2 keeps sep_load:
// decoding its two blurs from words there (163 -> 109 instructions a
// pixel) put a few pixels of 640x480 one step apart from the other paths
// (the same integers and one multiply each; the compiler's handling of
// the sums around them must differ), and the paths give the same bytes.
#define NPR_SEP_LOAD_WORD 1
vec4 sep_load_word(uint w) {
    float l = npr_word16(w);
    return vec4(l, l, 0.0, 0.0);
}

SepAcc sep_begin(ivec2 p, vec4 centre) {
    return SepAcc(centre.xy);
}

void sep_pair(inout SepAcc a, SepKernel k, vec4 lo, vec4 hi) {
    a.sum += k.g * (lo.xy + hi.xy);
}

vec4 sep_end(ivec2 p, SepAcc a, SepKernel k) {
    vec2 blur = a.sum / k.wsum;
    if (NPR_SUBPASS == 1) {
        return pc.exact8 != 0 ? vec4(npr_encode16(blur.x), npr_encode16(blur.y))
                              : vec4(blur, 0.0, 1.0);
    }
    return ink_over(p, dog_response(blur));
}
