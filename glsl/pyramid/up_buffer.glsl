// up.comp on the compute-buffer path (up_buffer2.comp and up_buffer4.comp
// set FACTOR): joint bilateral upsampling from packed buffers (the chain's
// input of the block, the low-resolution guide and the block's result)
// into the chain's other buffer, 8x16 pixels per invocation, the same
// weights as up.comp (see there). With the factor fixed, each pixel's
// cells and bilinear weights are constants; each cell row is unpacked
// once for the F full rows and 8 pixels that use it.
layout(push_constant) uniform Params {
    ivec2 size;   // the full-resolution picture written (buffer_io's names)
    int stride;
    int factor;   // FACTOR
    ivec2 small_size;
    int small_stride;
} pc;
#include "../include/buffer_io.glsl"
// The low-resolution guide and result as views of a pixel per texel
// (R32_UINT): a cell is one word, not a four-pixel texel and a pick.
layout(set = 0, binding = 2) uniform usamplerBuffer guide;
layout(set = 0, binding = 3) uniform usamplerBuffer small;

const int F = FACTOR;
// Cells under a row of BW pixels: from x0 / F - 1 to (x0 + BW - 1) / F + 1.
const int CX = BW / F + 2;

void main() {
    ivec2 o = ivec2(gl_GlobalInvocationID.xy) * ivec2(BW, BH);
    int c0 = o.x / F - 1;
    int cmax = pc.small_size.x - 1;
    // The cells' offsets in a row, clamped to the picture once.
    int cells[CX];
    [[unroll]] for (int k = 0; k < CX; k++) {
        cells[k] = clamp(c0 + k, 0, cmax);
    }
    // The two cell rows in use (row offsets; -1: none yet). Rows of a
    // block share them (F of them per cell row): each is unpacked once.
    int have0 = -1;
    int have1 = -1;
    vec3 g0[CX], g1[CX], s0[CX], s1[CX];
    for (int j = 0; j < BH; j++) {
        int y = o.y + j;
        float v = (float(y) + 0.5) / float(F) - 0.5;
        float r0f = floor(v);
        float fy = v - r0f;
        int r0 = clamp(int(r0f), 0, pc.small_size.y - 1) * pc.small_stride;
        int r1 = clamp(int(r0f) + 1, 0, pc.small_size.y - 1) * pc.small_stride;
        if (r0 != have0) {
            if (r0 == have1) {
                g0 = g1;
                s0 = s1;
            } else {
                [[unroll]] for (int k = 0; k < CX; k++) {
                    int a = r0 + cells[k];
                    g0[k] = npr_unpack(texelFetch(guide, a).x).rgb;
                    s0[k] = npr_unpack(texelFetch(small, a).x).rgb;
                }
            }
            have0 = r0;
        }
        if (r1 != have1) {
            [[unroll]] for (int k = 0; k < CX; k++) {
                int b = r1 + cells[k];
                g1[k] = npr_unpack(texelFetch(guide, b).x).rgb;
                s1[k] = npr_unpack(texelFetch(small, b).x).rgb;
            }
            have1 = r1;
        }
        // Padding pixels (right of and below the picture) are computed from
        // whatever the padding holds; they are never read.
        int base = (y * pc.stride + o.x) >> 2;
        uvec4 t0 = texelFetch(src, base);
        uvec4 t1 = texelFetch(src, base + 1);
        uint px[BW] = uint[BW](t0.x, t0.y, t0.z, t0.w, t1.x, t1.y, t1.z, t1.w);
        vec4 out_row[BW];
        [[unroll]] for (int i = 0; i < BW; i++) {
            vec4 g = npr_unpack(px[i]);
            // o.x is a multiple of F: the cell and weight are constants.
            float u = (float(i) + 0.5) / float(F) - 0.5;
            int k = int(floor(u)) + 1;
            float fx = u - floor(u);
            vec3 sum = vec3(0.0);
            float wsum = 0.0;
            const float range = 1.0 / (2.0 * 0.08 * 0.08);
            vec3 e;
            float w;
            e = g0[k] - g.rgb;
            w = (1.0 - fx) * (1.0 - fy) * (exp(-dot(e, e) * range) + 1e-4);
            sum += w * s0[k];
            wsum += w;
            e = g0[k + 1] - g.rgb;
            w = fx * (1.0 - fy) * (exp(-dot(e, e) * range) + 1e-4);
            sum += w * s0[k + 1];
            wsum += w;
            e = g1[k] - g.rgb;
            w = (1.0 - fx) * fy * (exp(-dot(e, e) * range) + 1e-4);
            sum += w * s1[k];
            wsum += w;
            e = g1[k + 1] - g.rgb;
            w = fx * fy * (exp(-dot(e, e) * range) + 1e-4);
            sum += w * s1[k + 1];
            wsum += w;
            out_row[i] = vec4(sum / wsum, g.a);
        }
        store_row(o.x, o.y + j, out_row);
    }
}
