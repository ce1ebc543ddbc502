#version 450
#extension GL_EXT_control_flow_attributes : require
// A camera frame in its native format (YUYV, NV12, RGB24, BGR24; tightly
// packed, as the capture thread hands it over) to packed RGBA8, a run of 8
// pixels of a row per invocation: the run's bytes come in as whole words
// (2-6 loads instead of 3 per pixel; per-lane loads are what lavapipe
// spends its time on). The arithmetic is the CPU reference's
// (src/capture/convert.rs), operation for operation: `precise` keeps the
// compiler from fusing multiply-adds and rounding is half away from zero
// like Rust's f32::round, so the bytes are the same.
layout(local_size_x = 8, local_size_y = 8) in;

const uint RUN = 8u;

layout(std430, binding = 0) readonly buffer Raw { uint raw[]; };
layout(std430, binding = 1) writeonly buffer Rgba { uint rgba[]; };
// The same buffer by 4 pixels, for runs that start on a multiple of 4.
layout(std430, binding = 1) writeonly buffer Rgba4 { uvec4 rgba4[]; };

layout(push_constant) uniform Params {
    uint width;
    uint height;
    // 0 RGB24, 1 BGR24, 2 YUYV, 3 NV12 (CameraFormat in src/filters/camera.rs).
    uint format;
    // f32 bits of 255/219 and 255/224 as Rust rounds them, so no constant
    // is folded differently by the shader compiler.
    uint luma_scale_bits;
    uint chroma_scale_bits;
} pc;

uint byte_at(uint i) {
    return (raw[i >> 2] >> ((i & 3u) * 8u)) & 0xffu;
}

// The 4 bytes from byte `b` on as one word (b need not be aligned; the
// bytes b..b+3 must lie in the frame, which keeps the second load in it).
uint word_at(uint b) {
    uint q = b >> 2;
    uint s = (b & 3u) * 8u;
    uint v = raw[q];
    if (s != 0u) {
        v = (v >> s) | (raw[q + 1u] << (32u - s));
    }
    return v;
}

uint byte_of(uint word, uint k) {
    return (word >> (k * 8u)) & 0xffu;
}

float round_half_away(float x) {
    float t = trunc(x);
    return abs(x - t) >= 0.5 ? t + sign(x) : t;
}

uint q(float x) {
    return uint(clamp(round_half_away(x), 0.0, 255.0));
}

uvec3 yuv_to_rgb(uint y, uint u, uint v) {
    float ls = uintBitsToFloat(pc.luma_scale_bits);
    float cs = uintBitsToFloat(pc.chroma_scale_bits);
    precise float yy = (float(y) - 16.0) * ls;
    precise float uu = (float(u) - 128.0) * cs;
    precise float vv = (float(v) - 128.0) * cs;
    precise float r = yy + 1.402 * vv;
    precise float g = yy - 0.344136 * uu - 0.714136 * vv;
    precise float b = yy + 1.772 * uu;
    return uvec3(q(r), q(g), q(b));
}

uint pack(uvec3 c) {
    return c.r | (c.g << 8u) | (c.b << 16u) | (255u << 24u);
}

// One pixel on its own: the ends of rows that do not hold a whole run.
uvec3 pixel(uint x, uint y) {
    uint w = pc.width;
    uint i = y * w + x;
    if (pc.format == 0u || pc.format == 1u) {
        uvec3 s = uvec3(byte_at(i * 3u), byte_at(i * 3u + 1u), byte_at(i * 3u + 2u));
        return pc.format == 0u ? s : s.zyx;
    } else if (pc.format == 2u) {
        // Two pixels share Y0 U Y1 V; rows hold ceil(w / 2) such pairs.
        uint m = y * ((w + 1u) / 2u) * 4u + (x / 2u) * 4u;
        return yuv_to_rgb(byte_at(m + (x % 2u) * 2u), byte_at(m + 1u), byte_at(m + 3u));
    }
    // The Y plane, then interleaved U V at half resolution (rounded up).
    uint cw = ((w + 1u) / 2u) * 2u;
    uint uv = w * pc.height + (y / 2u) * cw + (x / 2u) * 2u;
    return yuv_to_rgb(byte_at(i), byte_at(uv), byte_at(uv + 1u));
}

void main() {
    uint x0 = gl_GlobalInvocationID.x * RUN;
    uint y = gl_GlobalInvocationID.y;
    uint w = pc.width;
    if (x0 >= w || y >= pc.height) {
        return;
    }
    uint out0 = y * w + x0;
    if (x0 + RUN > w) {
        for (uint x = x0; x < w; x++) {
            rgba[out0 + x - x0] = pack(pixel(x, y));
        }
        return;
    }
    uvec3 c[RUN];
    if (pc.format == 0u || pc.format == 1u) {
        // 24 bytes: R G B of 8 pixels.
        uint a[6];
        [[unroll]] for (uint k = 0u; k < 6u; k++) {
            a[k] = word_at(out0 * 3u + k * 4u);
        }
        [[unroll]] for (uint p = 0u; p < RUN; p++) {
            uvec3 s;
            [[unroll]] for (uint j = 0u; j < 3u; j++) {
                s[j] = byte_of(a[(p * 3u + j) / 4u], (p * 3u + j) % 4u);
            }
            c[p] = pc.format == 0u ? s : s.zyx;
        }
    } else if (pc.format == 2u) {
        // 4 aligned words, each Y0 U Y1 V of a pair.
        uint m = (y * ((w + 1u) / 2u) + x0 / 2u) * 4u;
        [[unroll]] for (uint k = 0u; k < RUN / 2u; k++) {
            uint v = raw[m / 4u + k];
            uint u = byte_of(v, 1u);
            uint vv = byte_of(v, 3u);
            c[2u * k] = yuv_to_rgb(byte_of(v, 0u), u, vv);
            c[2u * k + 1u] = yuv_to_rgb(byte_of(v, 2u), u, vv);
        }
    } else {
        // 8 Y bytes, then U V of 4 pairs from the half-resolution plane.
        uint cw = ((w + 1u) / 2u) * 2u;
        uint uv = w * pc.height + (y / 2u) * cw + x0;
        uint ys[2] = uint[2](word_at(out0), word_at(out0 + 4u));
        uint cs[2] = uint[2](word_at(uv), word_at(uv + 4u));
        [[unroll]] for (uint p = 0u; p < RUN; p++) {
            uint cc = cs[p / 4u];
            uint k = (p / 2u) % 2u;
            c[p] = yuv_to_rgb(byte_of(ys[p / 4u], p % 4u), byte_of(cc, 2u * k), byte_of(cc, 2u * k + 1u));
        }
    }
    if (out0 % 4u == 0u) {
        rgba4[out0 / 4u] = uvec4(pack(c[0]), pack(c[1]), pack(c[2]), pack(c[3]));
        rgba4[out0 / 4u + 1u] = uvec4(pack(c[4]), pack(c[5]), pack(c[6]), pack(c[7]));
    } else {
        [[unroll]] for (uint p = 0u; p < RUN; p++) {
            rgba[out0 + p] = pack(c[p]);
        }
    }
}
