// Packed RGBA8 buffers for the compute-buffer paths: fastest on CPU devices
// such as lavapipe, where each invocation and each store has a fixed cost
// (PLATFORM-NOTES). Reads go through an R32G32B32A32_UINT uniform texel
// buffer, four packed pixels per fetch, unpacked in the shader; the rows in
// flight stay in registers. lavapipe stores SSBO data lane by lane, with a
// bounds check per component, so writes are 64-bit components: one store
// of eight pixels per row. Buffers are padded to whole workgroups, so no
// invocation exits early or masks stores.
#extension GL_ARB_gpu_shader_int64 : require
layout(set = 0, binding = 0) uniform usamplerBuffer src; // R32G32B32A32_UINT: 4 pixels per texel
layout(set = 0, binding = 1, std430) writeonly buffer Dst { u64vec4 dst[]; }; // 8 pixels per element

const int BW = 8; // pixels per invocation in x: one store per row
// Rows per invocation: 16 (8 and 32 measured slower; 32 also compiles 8x
// longer), or fewer where a filter says `#define NPR_ROWS n` before its
// body (n divides 32). lavapipe ends all loops of an invocation once their
// iterations reach 65535 in all, and the stores after them go astray: 128
// pixels of kuwahara's taps at radius 12 (up to 1225 a pixel) left rows of
// garbage. A filter with long loops takes fewer rows; user filters with a
// loop take one (src/filters/user.rs): 8191 iterations a pixel.
#ifndef NPR_ROWS
#define NPR_ROWS 16
#endif
#if NPR_ROWS < 1 || 32 % NPR_ROWS != 0
#error "NPR_ROWS must divide 32"
#endif
const int BH = NPR_ROWS;
// Workgroups cover 64x32 pixels (chain.rs BUFFER_BLOCK).
layout(local_size_x = 64 / BW, local_size_y = 32 / BH) in;

// 8-bit channels to floats with a multiply: the built-in unpack divides on
// lavapipe. The fragment path's texture reads round the same way.
vec4 npr_unpack(uint v) {
    return vec4((uvec4(v) >> uvec4(0u, 8u, 16u, 24u)) & 0xFFu) * (1.0 / 255.0);
}

// The 8-bit steps of v, rounded as packUnorm4x8 rounds, as floats.
vec4 npr_steps8(vec4 v) {
    return roundEven(clamp(v, 0.0, 1.0) * 255.0);
}

// packUnorm4x8 with a signed conversion (cheaper than unsigned on x86), kept
// vector-wide: the store's lane loop then only moves finished words.
uint npr_pack(vec4 v) {
    uvec4 q = uvec4(ivec4(npr_steps8(v)));
    return q.x | (q.y << 8u) | (q.z << 16u) | (q.w << 24u);
}

// v rounded to 8 bits, as storing and reloading it would round it.
vec4 npr_quantize8(vec4 v) {
    return npr_steps8(v) * (1.0 / 255.0);
}

uint64_t npr_pack2(vec4 a, vec4 b) {
    return packUint2x32(uvec2(npr_pack(a), npr_pack(b)));
}

// Stores BW packed pixels of row y starting at x0 (the stride is a
// multiple of 8 pixels).
void store_row(int x0, int y, vec4 v[BW]) {
    int base = (y * pc.stride + x0) / 8;
    [[unroll]] for (int k = 0; k < BW / 8; k++) {
        dst[base + k] = u64vec4(npr_pack2(v[8 * k], v[8 * k + 1]), npr_pack2(v[8 * k + 2], v[8 * k + 3]),
                                npr_pack2(v[8 * k + 4], v[8 * k + 5]), npr_pack2(v[8 * k + 6], v[8 * k + 7]));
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
    row[0] = npr_unpack(left.z);
    row[1] = npr_unpack(left.w);
    [[unroll]] for (int k = 0; k < BW / 4; k++) {
        uvec4 t = texelFetch(src, base + k);
        row[2 + 4 * k] = npr_unpack(t.x);
        row[3 + 4 * k] = npr_unpack(t.y);
        row[4 + 4 * k] = npr_unpack(t.z);
        row[5 + 4 * k] = npr_unpack(t.w);
    }
    uvec4 right = texelFetch(src, min(base + BW / 4, last));
    row[BW + 2] = npr_unpack(right.x);
    row[BW + 3] = npr_unpack(right.y);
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

