// down.comp on the compute-buffer path (down_buffer2.comp and
// down_buffer4.comp set FACTOR): from the chain's packed buffer to a packed
// low-resolution one, 8x16 low-resolution pixels per invocation, the same
// integer box mean. The picture never leaves the chain's buffers. Each
// full-resolution row segment is fetched four pixels at a time; a fetch
// per pixel, or a factor known only at run time (arrays indexed per lane),
// cost more here than the whole block's filtering.
layout(push_constant) uniform Params {
    ivec2 size;   // the low-resolution picture written (buffer_io's names)
    int stride;
    int factor;   // FACTOR
    ivec2 full_size;
    int full_stride;
} pc;
#include "../include/buffer_io.glsl"

uvec4 steps_of(uint v) {
    return (uvec4(v) >> uvec4(0u, 8u, 16u, 24u)) & 0xFFu;
}

void main() {
    ivec2 o = ivec2(gl_GlobalInvocationID.xy) * ivec2(BW, BH);
    const int F = FACTOR;
    const int SEG = BW * F; // full-resolution pixels per row segment
    int x0 = o.x * F;       // a multiple of 16: whole texels
    // The right border clamp only where the segment crosses it.
    bool inside = x0 + SEG <= pc.full_size.x;
    const uint n = uint(F * F);
    for (int j = 0; j < BH; j++) {
        // Padding rows repeat the last real one; they are never read.
        int qy = min(o.y + j, pc.size.y - 1);
        uvec4 sum[BW];
        [[unroll]] for (int i = 0; i < BW; i++) {
            sum[i] = uvec4(0u);
        }
        [[unroll]] for (int dy = 0; dy < F; dy++) {
            int y = min(qy * F + dy, pc.full_size.y - 1);
            int row = y * pc.full_stride;
            if (inside) {
                [[unroll]] for (int k = 0; k < SEG / 4; k++) {
                    uvec4 t = texelFetch(src, (row + x0) / 4 + k);
                    // Texel k holds pixels 4k .. 4k + 3 of the segment.
                    sum[(4 * k) / F] += steps_of(t.x);
                    sum[(4 * k + 1) / F] += steps_of(t.y);
                    sum[(4 * k + 2) / F] += steps_of(t.z);
                    sum[(4 * k + 3) / F] += steps_of(t.w);
                }
            } else {
                [[unroll]] for (int e = 0; e < SEG; e++) {
                    int i = row + min(x0 + e, pc.full_size.x - 1);
                    sum[e / F] += steps_of(texelFetch(src, i >> 2)[i & 3]);
                }
            }
        }
        vec4 out_row[BW];
        [[unroll]] for (int i = 0; i < BW; i++) {
            out_row[i] = vec4((sum[i] + n / 2u) / n) * (1.0 / 255.0);
        }
        store_row(o.x, o.y + j, out_row);
    }
}
