// The separable-kernel API of sampling filters (see filter_api.glsl), run
// pixel by pixel: the image and fragment paths sample each tap through
// src_at. The packed-buffer path runs the same sep_* calls in the same
// order, loading each row run once for the pixels of a row (its own main).
#ifdef NPR_SEPARABLE
#ifndef NPR_SEP_LOAD
vec4 sep_load(vec4 v) { return v; }
#endif

void sep_tap(ivec2 p, ivec2 dir, int i, inout SepKernel k, inout SepAcc a) {
    sep_next(k);
    sep_pair(a, k, sep_load(src_at(p - dir * i)), sep_load(src_at(p + dir * i)));
}

vec4 sep_pixel(ivec2 p, ivec2 dir) {
    SepAcc a = sep_begin(p, sep_load(src_at(p)));
    SepKernel k = sep_kernel();
    // A declared radius unrolls; otherwise (xdog, user filters) a loop.
    if (NPR_RADIUS > 0) {
        [[unroll]] for (int i = 1; i <= NPR_RADIUS; i++) {
            sep_tap(p, dir, i, k, a);
        }
    } else {
        int r = sep_radius();
        for (int i = 1; i <= r; i++) {
            sep_tap(p, dir, i, k, a);
        }
    }
    return sep_end(p, a, k);
}

// This pass's pixel: its declared taps, or filter_sample.
vec4 npr_sample(ivec2 p) {
    int d = sep_dir();
    if (d == 0) {
        return filter_sample(p);
    }
    return sep_pixel(p, d == 1 ? ivec2(1, 0) : ivec2(0, 1));
}
#else
vec4 npr_sample(ivec2 p) { return filter_sample(p); }
#endif
