// Thesis: Sobel edges per channel, weighted to grey; at or over the threshold
// the pixel is ink (black), else the background: the image, white or paper.
// P(0) threshold; the background (0 image, 1 white, 2 paper) is
// NPR_VARIANT, so only the one in use is compiled: with it a run-time
// branch, the paper's noise was compiled into every pixel of the packed
// path's 8x16 block (833 KB of SPIR-V, 1-1.5 s of lavapipe's pipeline
// build for any background).
vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,
                  vec4 bl, vec4 b, vec4 br) {
    vec3 gx = 2.0 * (l.rgb - r.rgb) + tl.rgb + bl.rgb - tr.rgb - br.rgb;
    vec3 gy = 2.0 * (t.rgb - b.rgb) + tl.rgb + tr.rgb - bl.rgb - br.rgb;
    vec3 s = abs(gx) + abs(gy);
    float g = 0.3 * s.r + 0.59 * s.g + 0.11 * s.b;
    // On 8-bit pixels g lies on a grid of 1/25500; half a step of slack
    // decides a tie (g exactly at the threshold) as "at" however the sum
    // rounds (lavapipe and the CPU reference once put a tie either side).
    if (g >= P(0) - 0.5 / 25500.0) {
        return vec4(0.0, 0.0, 0.0, c.a);
    }
    int background = NPR_VARIANT;
    if (background == 1) {
        return vec4(1.0, 1.0, 1.0, c.a);
    }
    if (background == 2) {
        return vec4(npr_paper(p), c.a);
    }
    return c;
}
