// Thesis: edge thickening. A pixel with more than one exactly black
// neighbour (of 8) turns black; real video is never exactly black.
float is_black(vec4 v) { return (v.r + v.g + v.b) == 0.0 ? 1.0 : 0.0; }
vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,
                  vec4 bl, vec4 b, vec4 br) {
    float n = is_black(tl) + is_black(t) + is_black(tr) + is_black(l) + is_black(r)
            + is_black(bl) + is_black(b) + is_black(br);
    return n > 1.0 ? vec4(0.0, 0.0, 0.0, c.a) : c;
}
