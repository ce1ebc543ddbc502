// Two iterations of the same filter per dispatch, fused in registers (no
// shared memory: on lavapipe a workgroup barrier costs far more than the
// recomputed halo). Each intermediate row is rounded to 8 bits exactly as
// the one-pass path stores it, and clamped at the borders as an image
// would be, so the result is byte-identical to two separate passes.
#include "../include/buffer_io.glsl"

// The first iteration's row y (clamped to the image, as reading a stored
// intermediate image would clamp), pixels x0 - 1 .. x0 + BW.
void intermediate_row(int x0, int y, out vec4 m[BW + 2]) {
    int yc = clamp(y, 0, pc.size.y - 1);
    vec4 a[BW + 4];
    vec4 b[BW + 4];
    vec4 c[BW + 4];
    load_wide(x0, yc - 1, a);
    load_wide(x0, yc, b);
    load_wide(x0, yc + 1, c);
    [[unroll]] for (int i = 0; i < BW + 2; i++) {
        vec4 v = filter_pixel(ivec2(x0 - 1 + i, yc),
            a[i], a[i + 1], a[i + 2], b[i], b[i + 1], b[i + 2], c[i], c[i + 1], c[i + 2]);
        m[i] = unpackUnorm4x8(packUnorm4x8(v));
    }
    if (x0 == 0) {
        m[0] = m[1];
    }
    [[unroll]] for (int i = 1; i < BW + 2; i++) {
        if (x0 - 1 + i > pc.size.x - 1) {
            m[i] = m[i - 1];
        }
    }
}

#define SOURCE_ROW intermediate_row
#include "../include/buffer_block.glsl"

void main() {
    filter_block();
}
