// Thesis: symmetric nearest neighbour. Of each opposite pair take the member
// closer to the centre (the first only when every channel is strictly
// closer), output the mean of the four picks: flat, edge-keeping regions.
// "Strictly closer" means by at least half an 8-bit step: on 8-bit data that
// is exactly the thesis' test, and an exact tie can no longer flip on float
// rounding (k/255 differences), which would otherwise make devices disagree.
const float SNN_TIE = 0.5 / 255.0;
vec3 snn_pick(vec3 c, vec3 first, vec3 second) {
    return all(lessThan(abs(c - first) + SNN_TIE, abs(c - second))) ? first : second;
}
vec4 filter_pixel(ivec2 p, vec4 tl, vec4 t, vec4 tr, vec4 l, vec4 c, vec4 r,
                  vec4 bl, vec4 b, vec4 br) {
    vec3 s = snn_pick(c.rgb, l.rgb, r.rgb) + snn_pick(c.rgb, t.rgb, b.rgb)
           + snn_pick(c.rgb, bl.rgb, tr.rgb) + snn_pick(c.rgb, br.rgb, tl.rgb);
    return vec4(npr_average(s, 4.0), c.a);
}
