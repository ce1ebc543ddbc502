// Halftone, as printed. An AM screen is a grid of `cell`-pixel cells turned
// by the screen angle; each cell's dot has the area of the ink it carries
// (radius cell * sqrt(ink / pi)), read from the input around the cell's
// centre, and its edge is anti-aliased over one pixel.
// - cmyk: four screens, C 15, M 75, Y 0, K 45 degrees (the classic angles,
//   against moire), with K = 1 - max(R, G, B), multiplied on white paper.
// - mono: black dots for Lab darkness (1 - L/100) at `angle`, on white.
// - shade: the image's own colour with black dots in its shadows only:
//   ink 2 (darkness - 0.5), so mid tones stay clean (comic print).
// - dither: ordered 8x8 Bayer thresholds per channel, `cell` pixels per
//   matrix entry: the 8-colour look of old displays.
#define NPR_SAMPLE
#include "../include/color.glsl"

// The input around the centre of p's cell in a screen turned by `deg`
// degrees: five taps, the centre and a quarter cell along each axis.
vec3 cell_colour(ivec2 p, float cell, float deg, out float dist) {
    float a = radians(deg);
    vec2 cs = vec2(cos(a), sin(a));
    vec2 x = vec2(p) + 0.5;
    // Screen coordinates: x turned by -angle.
    vec2 u = vec2(cs.x * x.x + cs.y * x.y, -cs.y * x.x + cs.x * x.y);
    vec2 centre = (floor(u / cell) + 0.5) * cell;
    dist = length(u - centre);
    vec3 sum = vec3(0.0);
    for (int k = 0; k < 5; k++) {
        vec2 o = k == 0 ? vec2(0.0) : vec2(k == 1 ? 1.0 : k == 2 ? -1.0 : 0.0,
                                           k == 3 ? 1.0 : k == 4 ? -1.0 : 0.0);
        vec2 c = centre + o * (0.25 * cell);
        // Back to the image: turned by +angle.
        vec2 q = vec2(cs.x * c.x - cs.y * c.y, cs.y * c.x + cs.x * c.y);
        sum += src_at(ivec2(floor(q))).rgb;
    }
    return sum * 0.2;
}

// Ink of a dot carrying `ink` (0..1) at distance `dist` from its centre.
float dot_ink(float ink, float dist, float cell) {
    float r = cell * sqrt(clamp(ink, 0.0, 1.0) * (1.0 / 3.14159265));
    return clamp(r - dist + 0.5, 0.0, 1.0);
}

float bayer8(ivec2 q) {
    // Bit-interleaved Bayer index of (x, y) mod 8.
    int x = q.x & 7;
    int y = q.y & 7;
    int v = y ^ x;
    int b = ((v & 1) << 5) | ((y & 1) << 4) | ((v & 2) << 2) | ((y & 2) << 1)
          | ((v & 4) >> 1) | ((y & 4) >> 2);
    return (float(b) + 0.5) * (1.0 / 64.0);
}

vec4 filter_sample(ivec2 p) {
    float cell = P(0);
    int mode = NPR_VARIANT;
    float angle = P(2);
    vec4 c = src_at(p);
    if (mode == 3) {
        float t = bayer8(p / max(int(cell), 1));
        return vec4(step(vec3(t), c.rgb), c.a);
    }
    float d;
    if (mode == 0) {
        float dc, dm, dy, dk;
        vec3 kc = cell_colour(p, cell, 45.0, dk);
        float k = 1.0 - max(kc.r, max(kc.g, kc.b));
        float ink_k = dot_ink(k, dk, cell);
        vec3 cc = cell_colour(p, cell, 15.0, dc);
        vec3 cm = cell_colour(p, cell, 75.0, dm);
        vec3 cy = cell_colour(p, cell, 0.0, dy);
        // Each screen's own cell gives its ink (its K from the same cell).
        float sc = 1.0 - max(cc.r, max(cc.g, cc.b));
        float sm = 1.0 - max(cm.r, max(cm.g, cm.b));
        float sy = 1.0 - max(cy.r, max(cy.g, cy.b));
        float ic = sc < 1.0 ? (1.0 - cc.r - sc) / (1.0 - sc) : 0.0;
        float im = sm < 1.0 ? (1.0 - cm.g - sm) / (1.0 - sm) : 0.0;
        float iy = sy < 1.0 ? (1.0 - cy.b - sy) / (1.0 - sy) : 0.0;
        vec3 cmy = vec3(dot_ink(ic, dc, cell), dot_ink(im, dm, cell), dot_ink(iy, dy, cell));
        return vec4((1.0 - cmy) * (1.0 - ink_k), c.a);
    }
    vec3 cc = cell_colour(p, cell, angle, d);
    float dark = 1.0 - clamp(npr_lightness(cc) * 0.01, 0.0, 1.0);
    if (mode == 1) {
        return vec4(vec3(1.0 - dot_ink(dark, d, cell)), c.a);
    }
    float shadow = max(dark - 0.5, 0.0) * 2.0;
    return vec4(c.rgb * (1.0 - dot_ink(shadow, d, cell)), c.a);
}
