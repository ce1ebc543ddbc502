// Thesis: iterated 3x3 mean. Removes noise and simplifies edges.
vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,
                  vec4 bl, vec4 b, vec4 br) {
    vec3 s = tl.rgb + t.rgb + tr.rgb + l.rgb + c.rgb + r.rgb + bl.rgb + b.rgb + br.rgb;
    return vec4(npr_average(s, 9.0), c.a);
}
