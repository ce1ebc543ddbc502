#version 450
// A camera frame in its native format (YUYV, NV12, RGB24, BGR24; tightly
// packed, as the capture thread hands it over) to packed RGBA8, one pixel
// per invocation. The arithmetic is the CPU reference's
// (src/capture/convert.rs), operation for operation: `precise` keeps the
// compiler from fusing multiply-adds and rounding is half away from zero
// like Rust's f32::round, so the bytes are the same.
layout(local_size_x = 16, local_size_y = 16) in;

layout(std430, binding = 0) readonly buffer Raw { uint raw[]; };
layout(std430, binding = 1) writeonly buffer Rgba { uint rgba[]; };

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

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    uint w = pc.width;
    uint h = pc.height;
    if (p.x >= w || p.y >= h) {
        return;
    }
    uint i = p.y * w + p.x;
    uvec3 c;
    if (pc.format == 0u || pc.format == 1u) {
        uvec3 s = uvec3(byte_at(i * 3u), byte_at(i * 3u + 1u), byte_at(i * 3u + 2u));
        c = pc.format == 0u ? s : s.zyx;
    } else if (pc.format == 2u) {
        // Two pixels share Y0 U Y1 V; rows hold ceil(w / 2) such pairs.
        uint m = p.y * ((w + 1u) / 2u) * 4u + (p.x / 2u) * 4u;
        c = yuv_to_rgb(byte_at(m + (p.x % 2u) * 2u), byte_at(m + 1u), byte_at(m + 3u));
    } else {
        // The Y plane, then interleaved U V at half resolution (rounded up).
        uint cw = ((w + 1u) / 2u) * 2u;
        uint uv = w * h + (p.y / 2u) * cw + (p.x / 2u) * 2u;
        c = yuv_to_rgb(byte_at(i), byte_at(uv), byte_at(uv + 1u));
    }
    rgba[i] = c.r | (c.g << 8u) | (c.b << 16u) | (255u << 24u);
}
