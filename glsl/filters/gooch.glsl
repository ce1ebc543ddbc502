// Thesis: Gooch cool-to-warm colouring of the video, grey intensity as t.
// P(0..2) surface, P(3..5) warm, P(6..8) cool, P(9) diffuse_warm, P(10) diffuse_cool.
// Reads only its own pixel (c): never fused.
#define NPR_POINTWISE
vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,
                  vec4 bl, vec4 b, vec4 br) {
    vec3 surface = P3(0);
    vec3 cool = min(P3(6) + P(10) * surface, vec3(1.0));
    vec3 warm = min(P3(3) + P(9) * surface, vec3(1.0));
    float i = (c.r + c.g + c.b) / 3.0;
    return vec4(mix(cool, warm, i), c.a);
}
