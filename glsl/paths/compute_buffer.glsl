// Compute on packed RGBA8 buffers, 8x4 pixels per invocation: fastest on CPU
// devices such as lavapipe, where each invocation and each store has a fixed
// cost (PLATFORM-NOTES). Reads go through an R32G32B32A32_UINT uniform
// texel buffer, four packed pixels per fetch, unpacked in the shader, writes are 4 pixels per store, and
// the 3 rows in flight stay in registers.
layout(local_size_x = 8, local_size_y = 4) in;
layout(set = 0, binding = 0) uniform usamplerBuffer src; // R32G32B32A32_UINT: 4 pixels per texel
layout(set = 0, binding = 1, std430) writeonly buffer Dst { uvec4 dst[]; };

const int BW = 8; // pixels per invocation in x (BW/4 uvec4 stores)
const int BH = 8; // rows per invocation

// Loads the BW + 2 pixels x0 - 1 .. x0 + BW of row y (clamped to the
// image), four pixels per fetch: x0 is a multiple of BW, so the row is
// covered by the texels x0/4 - 1 .. x0/4 + BW/4.
void load_row(int x0, int y, out vec4 row[BW + 2]) {
    y = clamp(y, 0, pc.size.y - 1);
    int base = (y * pc.stride + x0) / 4;
    int first = y * pc.stride / 4;
    uvec4 left = texelFetch(src, max(base - 1, first));
    row[0] = unpackUnorm4x8(left.w);
    [[unroll]] for (int k = 0; k < BW / 4; k++) {
        uvec4 t = texelFetch(src, base + k);
        row[1 + 4 * k] = unpackUnorm4x8(t.x);
        row[2 + 4 * k] = unpackUnorm4x8(t.y);
        row[3 + 4 * k] = unpackUnorm4x8(t.z);
        row[4 + 4 * k] = unpackUnorm4x8(t.w);
    }
    // The texel after the block, kept inside the row (past the row's end
    // it is replaced by the clamp below).
    row[BW + 1] = unpackUnorm4x8(texelFetch(src, min(base + BW / 4, first + pc.stride / 4 - 1)).x);
    // Clamp at the borders: the left neighbour of pixel 0 is itself, and
    // everything past the last pixel repeats it.
    if (x0 == 0) {
        row[0] = row[1];
    }
    [[unroll]] for (int i = 1; i < BW + 2; i++) {
        if (x0 - 1 + i > pc.size.x - 1) {
            row[i] = row[i - 1];
        }
    }
}

void main() {
    // Buffers are padded to whole workgroups in both directions, so every
    // invocation reads clamped pixels and stores in bounds: no divergent
    // exit, no masked stores (on CPU devices a masked store is a per-lane loop).
    ivec2 o = ivec2(gl_GlobalInvocationID.xy) * ivec2(BW, BH);
    // Loops are unrolled so that the rows live in registers: on lavapipe a
    // local array indexed at run time becomes per-lane memory traffic.
    vec4 above[BW + 2];
    vec4 mid[BW + 2];
    vec4 below[BW + 2];
    load_row(o.x, o.y - 1, above);
    load_row(o.x, o.y, mid);
    [[unroll]] for (int j = 0; j < BH; j++) {
        int y = o.y + j;
        load_row(o.x, y + 1, below);
        uint packed[BW];
        [[unroll]] for (int i = 0; i < BW; i++) {
            vec4 v = filter_pixel(ivec2(o.x + i, y),
                above[i], above[i + 1], above[i + 2],
                mid[i], mid[i + 1], mid[i + 2],
                below[i], below[i + 1], below[i + 2]);
            packed[i] = packUnorm4x8(v);
        }
        // Padding pixels are written but never read (loads clamp to size).
        int base = (y * pc.stride + o.x) / 4;
        [[unroll]] for (int k = 0; k < BW / 4; k++) {
            dst[base + k] = uvec4(packed[4 * k], packed[4 * k + 1], packed[4 * k + 2], packed[4 * k + 3]);
        }
        [[unroll]] for (int i = 0; i < BW + 2; i++) {
            above[i] = mid[i];
            mid[i] = below[i];
        }
    }
}
