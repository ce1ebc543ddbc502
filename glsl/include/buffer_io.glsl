// Packed RGBA8 buffers for the compute-buffer paths: fastest on CPU devices
// such as lavapipe, where each invocation and each store has a fixed cost
// (PLATFORM-NOTES). Reads go through an R32G32B32A32_UINT uniform texel
// buffer, four packed pixels per fetch, unpacked in the shader; writes are
// four pixels per store; the rows in flight stay in registers. Buffers are
// padded to whole workgroups, so no invocation exits early or masks stores.
layout(local_size_x = 8, local_size_y = 2) in;
layout(set = 0, binding = 0) uniform usamplerBuffer src; // R32G32B32A32_UINT: 4 pixels per texel
layout(set = 0, binding = 1, std430) writeonly buffer Dst { uvec4 dst[]; };

const int BW = 8; // pixels per invocation in x (BW/4 uvec4 stores)
const int BH = 16; // rows per invocation

// Stores BW packed pixels of row y starting at x0.
void store_row(int x0, int y, vec4 v[BW]) {
    int base = (y * pc.stride + x0) / 4;
    [[unroll]] for (int k = 0; k < BW / 4; k++) {
        dst[base + k] = uvec4(packUnorm4x8(v[4 * k]), packUnorm4x8(v[4 * k + 1]),
                              packUnorm4x8(v[4 * k + 2]), packUnorm4x8(v[4 * k + 3]));
    }
}

// Loads the BW + 4 pixels x0 - 2 .. x0 + BW + 1 of row y (clamped), for
// the fused path's intermediate row, which itself needs a 1-pixel halo.
void load_wide(int x0, int y, out vec4 row[BW + 4]) {
    y = clamp(y, 0, pc.size.y - 1);
    int base = (y * pc.stride + x0) / 4;
    int first = y * pc.stride / 4;
    int last = first + pc.stride / 4 - 1;
    uvec4 left = texelFetch(src, max(base - 1, first));
    row[0] = unpackUnorm4x8(left.z);
    row[1] = unpackUnorm4x8(left.w);
    [[unroll]] for (int k = 0; k < BW / 4; k++) {
        uvec4 t = texelFetch(src, base + k);
        row[2 + 4 * k] = unpackUnorm4x8(t.x);
        row[3 + 4 * k] = unpackUnorm4x8(t.y);
        row[4 + 4 * k] = unpackUnorm4x8(t.z);
        row[5 + 4 * k] = unpackUnorm4x8(t.w);
    }
    uvec4 right = texelFetch(src, min(base + BW / 4, last));
    row[BW + 2] = unpackUnorm4x8(right.x);
    row[BW + 3] = unpackUnorm4x8(right.y);
    if (x0 == 0) {
        row[1] = row[2];
        row[0] = row[2];
    }
    [[unroll]] for (int i = 1; i < BW + 4; i++) {
        if (x0 - 2 + i > pc.size.x - 1) {
            row[i] = row[i - 1];
        }
    }
}

// Loads the BW + 2 pixels x0 - 1 .. x0 + BW of row y (clamped); the unused
// outermost pixels of the wide load cost nothing once compiled.
void load_row(int x0, int y, out vec4 row[BW + 2]) {
    vec4 wide[BW + 4];
    load_wide(x0, y, wide);
    [[unroll]] for (int i = 0; i < BW + 2; i++) {
        row[i] = wide[i + 1];
    }
}

