// One filter pass per dispatch, 8x16 pixels per invocation (see
// include/buffer_io.glsl).
#include "../include/buffer_io.glsl"
#ifdef NPR_SAMPLE
// The step's input (sampling filters that declare `original`).
layout(set = 0, binding = 2) uniform usamplerBuffer orig;
vec4 packed_at(usamplerBuffer b, ivec2 q) {
    q = clamp(q, ivec2(0), pc.size - 1);
    int i = q.y * pc.stride + q.x;
    return npr_unpack(texelFetch(b, i >> 2)[i & 3]);
}
vec4 src_at(ivec2 q) { return packed_at(src, q); }
vec4 orig_at(ivec2 q) { return packed_at(orig, q); }

// A sampling filter: BW pixels of BH rows per invocation, one store per row.
void main() {
    ivec2 o = ivec2(gl_GlobalInvocationID.xy) * ivec2(BW, BH);
    for (int j = 0; j < BH; j++) {
        vec4 out_row[BW];
        [[unroll]] for (int i = 0; i < BW; i++) {
            out_row[i] = filter_sample(ivec2(o.x + i, o.y + j));
        }
        // Padding pixels are written but never read (loads clamp to size).
        store_row(o.x, o.y + j, out_row);
    }
}
#else
#define SOURCE_ROW load_row
// Image rows need no set-up and clamp at the top on their own.
#define SOURCE_BEGIN(x0, y)
#define SOURCE_TOP(y0, above, mid)
#include "../include/buffer_block.glsl"

void main() {
    filter_block();
}
#endif
