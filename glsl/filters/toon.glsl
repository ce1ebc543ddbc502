// Thesis: toon colouring of the video with the toon object shader's bands,
// grey intensity in place of light intensity. P(0..2) color1, P(3..5) color2.
// Reads only its own pixel (c): never fused.
#define NPR_POINTWISE
vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,
                  vec4 bl, vec4 b, vec4 br) {
    float i = (c.r + c.g + c.b) / 3.0;
    vec3 col = vec3(0.0);
    if (i > 0.98) {
        col = vec3(0.8);
    } else if (i > 0.5) {
        col = P3(0);
    } else if (i > 0.25) {
        col = P3(3);
    }
    return vec4(col, c.a);
}
