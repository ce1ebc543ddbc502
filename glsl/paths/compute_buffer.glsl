// Compute on packed RGBA8 buffers, 8x4 pixels per invocation: fastest on CPU
// devices such as lavapipe, where each invocation and each store has a fixed
// cost (PLATFORM-NOTES). Reads go through an R32_UINT uniform texel
// buffer, unpacked in the shader (cheaper there than a format conversion), writes are 4 pixels per store, and
// the 3 rows in flight stay in registers.
layout(local_size_x = 8, local_size_y = 4) in;
layout(set = 0, binding = 0) uniform usamplerBuffer src;
layout(set = 0, binding = 1, std430) writeonly buffer Dst { uvec4 dst[]; };

const int BW = 8; // pixels per invocation in x (BW/4 uvec4 stores)
const int BH = 8; // rows per invocation

vec4 fetch(int x, int y) {
    x = clamp(x, 0, pc.size.x - 1);
    y = clamp(y, 0, pc.size.y - 1);
    return unpackUnorm4x8(texelFetch(src, y * pc.stride + x).r);
}

void main() {
    ivec2 o = ivec2(gl_GlobalInvocationID.xy) * ivec2(BW, BH);
    if (o.x >= pc.size.x || o.y >= pc.size.y) {
        return;
    }
    // Loops are unrolled so that the rows live in registers: on lavapipe a
    // local array indexed at run time becomes per-lane memory traffic.
    vec4 above[BW + 2];
    vec4 mid[BW + 2];
    vec4 below[BW + 2];
    [[unroll]] for (int i = 0; i < BW + 2; i++) {
        above[i] = fetch(o.x - 1 + i, o.y - 1);
        mid[i] = fetch(o.x - 1 + i, o.y);
    }
    [[unroll]] for (int j = 0; j < BH; j++) {
        int y = o.y + j;
        [[unroll]] for (int i = 0; i < BW + 2; i++) {
            below[i] = fetch(o.x - 1 + i, y + 1);
        }
        uint packed[BW];
        [[unroll]] for (int i = 0; i < BW; i++) {
            vec4 v = filter_pixel(ivec2(o.x + i, y),
                above[i], above[i + 1], above[i + 2],
                mid[i], mid[i + 1], mid[i + 2],
                below[i], below[i + 1], below[i + 2]);
            packed[i] = packUnorm4x8(v);
        }
        // Rows are padded to a multiple of BW pixels, so both stores are in
        // bounds; padding pixels are never read (fetch clamps to size).
        if (y < pc.size.y) {
            int base = (y * pc.stride + o.x) / 4;
            [[unroll]] for (int k = 0; k < BW / 4; k++) {
                dst[base + k] = uvec4(packed[4 * k], packed[4 * k + 1], packed[4 * k + 2], packed[4 * k + 3]);
            }
        }
        [[unroll]] for (int i = 0; i < BW + 2; i++) {
            above[i] = mid[i];
            mid[i] = below[i];
        }
    }
}
