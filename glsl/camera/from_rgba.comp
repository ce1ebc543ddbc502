#version 450
// The frame's picture to YUYV or YU12 (BT.601 limited range) for a virtual
// webcam or a recording: the inverse of to_rgba.comp, so only the smaller
// YUV frame is read back. One invocation per output word; each computes its
// four bytes from the pixels they come from (no two invocations write one
// word, for any width). The arithmetic is the CPU reference's
// (src/outputs/mod.rs, from_rgba), operation for operation: `precise` keeps
// multiply-adds unfused, constants arrive as the f32 bits Rust rounded, and
// rounding is half away from zero like f32::round.
layout(local_size_x = 64) in;

layout(binding = 0, rgba8) uniform readonly image2D picture;
layout(std430, binding = 1) writeonly buffer Out { uint words[]; };

layout(push_constant) uniform Params {
    uint width;
    uint height;
    // 0 YUYV, 1 YU12 (VideoFormat in src/outputs/mod.rs).
    uint format;
    uint word_count;
    // Invocations per row of the dispatch grid (large frames use two dimensions).
    uint row_invocations;
    uint luma_scale_bits;
    uint cb_scale_bits;
    uint cr_scale_bits;
} pc;

float round_half_away(float x) {
    float t = trunc(x);
    return abs(x - t) >= 0.5 ? t + sign(x) : t;
}

uint q(float x) {
    return uint(clamp(round_half_away(x), 0.0, 255.0));
}

// Luma, Cb, Cr of a pixel before rounding.
vec3 yuv_at(uint x, uint y) {
    // UNORM8 reads back as n/255: the byte again, exactly.
    vec3 c = round(imageLoad(picture, ivec2(x, y)).rgb * 255.0);
    precise float l = 0.299 * c.r + 0.587 * c.g + 0.114 * c.b;
    precise float yy = 16.0 + l * uintBitsToFloat(pc.luma_scale_bits);
    precise float cb = (c.b - l) * uintBitsToFloat(pc.cb_scale_bits) + 128.0;
    precise float cr = (c.r - l) * uintBitsToFloat(pc.cr_scale_bits) + 128.0;
    return vec3(yy, cb, cr);
}

uint yu12_byte(uint k) {
    uint w = pc.width;
    uint h = pc.height;
    uint luma = w * h;
    if (k < luma) {
        return q(yuv_at(k % w, k / w).x);
    }
    k -= luma;
    uint cw = w / 2u;
    uint plane = cw * (h / 2u);
    uint ch = k < plane ? 1u : 2u;
    if (ch == 2u) {
        k -= plane;
    }
    if (k >= plane) {
        return 0u; // padding of the last word
    }
    uint x = (k % cw) * 2u;
    uint y = (k / cw) * 2u;
    precise float s = yuv_at(x, y)[ch] + yuv_at(x + 1u, y)[ch] + yuv_at(x, y + 1u)[ch]
        + yuv_at(x + 1u, y + 1u)[ch];
    return q(s * 0.25);
}

void main() {
    uint i = gl_GlobalInvocationID.y * pc.row_invocations + gl_GlobalInvocationID.x;
    if (i >= pc.word_count || gl_GlobalInvocationID.x >= pc.row_invocations) {
        return;
    }
    uint word;
    if (pc.format == 0u) {
        // Word i is pixel pair i: Y0 U Y1 V.
        uint pairs = pc.width / 2u;
        uint x = (i % pairs) * 2u;
        uint y = i / pairs;
        vec3 a = yuv_at(x, y);
        vec3 b = yuv_at(x + 1u, y);
        precise float u = (a.y + b.y) * 0.5;
        precise float v = (a.z + b.z) * 0.5;
        word = q(a.x) | (q(u) << 8u) | (q(b.x) << 16u) | (q(v) << 24u);
    } else {
        word = yu12_byte(i * 4u) | (yu12_byte(i * 4u + 1u) << 8u)
            | (yu12_byte(i * 4u + 2u) << 16u) | (yu12_byte(i * 4u + 3u) << 24u);
    }
    words[i] = word;
}
