// sRGB (the frames' 8-bit encoding) <-> CIELab, D65 white, L in 0..100.
// Mirrored in the tests' CPU reference (tests/common/reference.rs).

// pow() is log2 and exp2 in software on lavapipe, most of a Lab
// conversion's cost; these curves are polynomials and a Newton root of the
// same accuracy at 8 bits (scripts/fit-color.py fits them and prints their
// errors): quantize takes half the time it took with pow() on lavapipe.
// sRGB -> linear: relative error 4.6e-5 at every 8-bit code (9e-4 of
// lightness on greys, under the 16-bit intermediates' step).
float npr_srgb_to_linear(float c) {
    float p = ((((((1.350947917e-01 * c - 5.200314522e-01) * c + 8.602699041e-01) * c
                  - 8.680654168e-01) * c + 8.739000559e-01) * c + 4.824475348e-01) * c
               + 3.556035832e-02) * c + 8.475551731e-04;
    return c <= 0.04045 ? c * (1.0 / 12.92) : p;
}
// linear -> sRGB: c^(1/2.4) = t^(5/3) of t = c^(1/4); absolute error
// 1.7e-6 (4e-4 of an 8-bit step).
float npr_linear_to_srgb(float c) {
    float t = sqrt(sqrt(c));
    float p = (((((6.149129942e-02 * t - 2.900824547e-01) * t + 6.054686904e-01) * t
                 - 7.952278256e-01) * t + 1.289313316e+00) * t + 1.334377080e-01) * t
              - 4.399762955e-03;
    return c <= 0.0031308 ? 12.92 * c : 1.055 * p - 0.055;
}
// Cube root: 1 / cbrt by three Newton steps (no division) from an
// exponent-bits guess; relative error 4e-7. For t >= 0.
float npr_cbrt(float t) {
    float r = uintBitsToFloat(0x54a2fa8cu - floatBitsToUint(t) / 3u);
    r = r * (4.0 - t * r * r * r) * (1.0 / 3.0);
    r = r * (4.0 - t * r * r * r) * (1.0 / 3.0);
    r = r * (4.0 - t * r * r * r) * (1.0 / 3.0);
    return t * r * r;
}
float npr_lab_f(float t) {
    // (6/29)^3 and 1 / (3 (6/29)^2)
    return t > 0.008856452 ? npr_cbrt(t) : t * 7.787037 + 4.0 / 29.0;
}
float npr_lab_finv(float t) {
    return t > 6.0 / 29.0 ? t * t * t : (t - 4.0 / 29.0) * (1.0 / 7.787037);
}

// Lab lightness alone (the luminance DoG filters and the quantizer use).
float npr_lightness(vec3 rgb) {
    float y = 0.2126729 * npr_srgb_to_linear(rgb.r) + 0.7151522 * npr_srgb_to_linear(rgb.g)
            + 0.0721750 * npr_srgb_to_linear(rgb.b);
    return 116.0 * npr_lab_f(y) - 16.0;
}

vec3 npr_rgb_to_lab(vec3 rgb) {
    vec3 l = vec3(npr_srgb_to_linear(rgb.r), npr_srgb_to_linear(rgb.g),
                  npr_srgb_to_linear(rgb.b));
    float x = (0.4124564 * l.r + 0.3575761 * l.g + 0.1804375 * l.b) * (1.0 / 0.95047);
    float y = 0.2126729 * l.r + 0.7151522 * l.g + 0.0721750 * l.b;
    float z = (0.0193339 * l.r + 0.1191920 * l.g + 0.9503041 * l.b) * (1.0 / 1.08883);
    float fx = npr_lab_f(x);
    float fy = npr_lab_f(y);
    float fz = npr_lab_f(z);
    return vec3(116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz));
}

vec3 npr_lab_to_rgb(vec3 lab) {
    float fy = (lab.x + 16.0) * (1.0 / 116.0);
    float x = 0.95047 * npr_lab_finv(fy + lab.y * (1.0 / 500.0));
    float y = npr_lab_finv(fy);
    float z = 1.08883 * npr_lab_finv(fy - lab.z * (1.0 / 200.0));
    vec3 l = vec3(3.2404542 * x - 1.5371385 * y - 0.4985314 * z,
                  -0.9692660 * x + 1.8760108 * y + 0.0415560 * z,
                  0.0556434 * x - 0.2040259 * y + 1.0572252 * z);
    l = clamp(l, 0.0, 1.0);
    return vec3(npr_linear_to_srgb(l.r), npr_linear_to_srgb(l.g), npr_linear_to_srgb(l.b));
}

// [0, 1] in two 8-bit channels (hi, lo): exact through an rgba8 store, so a
// sampling filter can keep 16 bits between its passes.
vec2 npr_encode16(float v) {
    float q = floor(clamp(v, 0.0, 1.0) * 65535.0 + 0.5);
    float hi = floor(q * (1.0 / 256.0));
    return vec2(hi, q - hi * 256.0) * (1.0 / 255.0);
}
float npr_decode16(vec2 e) {
    vec2 b = floor(e * 255.0 + 0.5);
    return (b.x * 256.0 + b.y) * (1.0 / 65535.0);
}
// The same from the first two bytes of a packed pixel (packed buffers),
// without the 8-bit floats.
float npr_word16(uint w) {
    return float(((w & 0xFFu) << 8u) | ((w >> 8u) & 0xFFu)) * (1.0 / 65535.0);
}

// Lab in an intermediate: with 8-bit targets L at 16 bits (r, g) and a, b
// in whole units (b, a channels, offset 128); plain floats otherwise.
vec4 npr_lab_encode(vec3 lab) {
    if (pc.exact8 == 0) {
        return vec4(lab, 1.0);
    }
    vec2 ab = clamp(floor(lab.yz + 128.5), 0.0, 255.0) * (1.0 / 255.0);
    return vec4(npr_encode16(lab.x * 0.01), ab);
}
vec3 npr_lab_decode(vec4 e) {
    if (pc.exact8 == 0) {
        return e.xyz;
    }
    return vec3(npr_decode16(e.xy) * 100.0, floor(e.zw * 255.0 + 0.5) - 128.0);
}
