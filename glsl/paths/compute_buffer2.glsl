// Two iterations of the same filter per dispatch, fused in registers (no
// shared memory: on lavapipe a workgroup barrier costs far more than the
// recomputed halo). Each intermediate row is rounded to 8 bits exactly as
// the one-pass path stores it, and clamped at the borders as an image
// would be, so the result is byte-identical to two separate passes.
#include "../include/buffer_io.glsl"
#if defined(NPR_SAMPLE) || defined(NPR_POINTWISE)
// Sampling and pointwise filters are never fused (chain.rs): an empty module.
void main() {}
#else

// Source rows y - 1, y, y + 1 of the next intermediate row y: each source
// row is loaded once per block, not once per intermediate row that uses it.
vec4 win0[BW + 4];
vec4 win1[BW + 4];
vec4 win2[BW + 4];
vec4 last_row[BW + 2];

void source_begin(int x0, int y) {
    load_wide(x0, y - 1, win1);
    load_wide(x0, y, win2);
}

// The first iteration's row y, pixels x0 - 1 .. x0 + BW, clamped to the
// image as reading a stored intermediate image would clamp. Called for
// consecutive rows.
void intermediate_row(int x0, int y, out vec4 m[BW + 2]) {
    [[unroll]] for (int i = 0; i < BW + 4; i++) {
        win0[i] = win1[i];
        win1[i] = win2[i];
    }
    load_wide(x0, y + 1, win2);
    [[unroll]] for (int i = 0; i < BW + 2; i++) {
        vec4 v = filter_pixel(ivec2(x0 - 1 + i, y),
            win0[i], win0[i + 1], win0[i + 2], win1[i], win1[i + 1], win1[i + 2],
            win2[i], win2[i + 1], win2[i + 2]);
        m[i] = npr_quantize8(v);
    }
    if (x0 == 0) {
        m[0] = m[1];
    }
    [[unroll]] for (int i = 1; i < BW + 2; i++) {
        if (x0 - 1 + i > pc.size.x - 1) {
            m[i] = m[i - 1];
        }
    }
    // Below the image the intermediate rows repeat its last row.
    if (y > pc.size.y - 1) {
        m = last_row;
    }
    last_row = m;
}

// Above the image the first intermediate row repeats row 0.
void source_top(int y0, inout vec4 above[BW + 2], vec4 mid[BW + 2]) {
    if (y0 == 0) {
        above = mid;
    }
}

#define SOURCE_BEGIN source_begin
#define SOURCE_ROW intermediate_row
#define SOURCE_TOP source_top
#include "../include/buffer_block.glsl"

void main() {
    filter_block();
}
#endif
