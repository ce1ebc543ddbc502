#version 450
// The frame's picture to YUYV or YU12 (BT.601 limited range) for a virtual
// webcam or a recording: the inverse of to_rgba.comp, so only the smaller
// YUV frame is read back. The picture arrives as packed RGBA8 (copied into
// a buffer, read four pixels per texel fetch: per-lane image reads and
// buffer loads are what cost on lavapipe, see PLATFORM-NOTES).
// Widths that are a multiple of 8 take the block path: an invocation
// converts 8x2 pixels and stores whole words. Other (even) widths take the
// word path: an invocation computes one output word from the pixels its
// four bytes come from (no two invocations write one word).
// The arithmetic is the CPU reference's (src/outputs/mod.rs, from_rgba),
// operation for operation: `precise` keeps multiply-adds unfused, constants
// arrive as the f32 bits Rust rounded, rounding is half away from zero like
// f32::round; both paths give the same bytes.
layout(local_size_x = 64) in;

layout(binding = 0) uniform usamplerBuffer rgba;
layout(std430, binding = 1) writeonly buffer Out { uint words[]; };

layout(push_constant) uniform Params {
    uint width;
    uint height;
    // Bit 0: 0 YUYV, 1 YU12 (VideoFormat in src/outputs/mod.rs); bit 1:
    // the block path (width a multiple of 8, height even).
    uint mode;
    // Invocations of the dispatch: blocks (block path) or output words.
    uint count;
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

// Luma, Cb, Cr of a packed pixel before rounding.
vec3 yuv(uint p) {
    vec3 c = vec3(float(p & 0xffu), float((p >> 8u) & 0xffu), float((p >> 16u) & 0xffu));
    precise float l = 0.299 * c.r + 0.587 * c.g + 0.114 * c.b;
    precise float yy = 16.0 + l * uintBitsToFloat(pc.luma_scale_bits);
    precise float cb = (c.b - l) * uintBitsToFloat(pc.cb_scale_bits) + 128.0;
    precise float cr = (c.r - l) * uintBitsToFloat(pc.cr_scale_bits) + 128.0;
    return vec3(yy, cb, cr);
}

uint pixel(uint x, uint y) {
    uint i = y * pc.width + x;
    return texelFetch(rgba, int(i >> 2u))[i & 3u];
}

uint pack4(uint a, uint b, uint c, uint d) {
    return a | (b << 8u) | (c << 16u) | (d << 24u);
}

float mean4(float a, float b, float c, float d) {
    precise float s = a + b + c + d;
    return s * 0.25;
}

float mean2(float a, float b) {
    precise float s = a + b;
    return s * 0.5;
}

// 8x2 pixels at (x, y): two texel fetches per row.
void block(uint x, uint y) {
    uint w = pc.width;
    uint format = pc.mode & 1u;
    vec3 p[2][8];
    for (uint r = 0u; r < 2u; r++) {
        uint i = ((y + r) * w + x) >> 2u;
        uvec4 a = texelFetch(rgba, int(i));
        uvec4 b = texelFetch(rgba, int(i + 1u));
        p[r][0] = yuv(a.x); p[r][1] = yuv(a.y); p[r][2] = yuv(a.z); p[r][3] = yuv(a.w);
        p[r][4] = yuv(b.x); p[r][5] = yuv(b.y); p[r][6] = yuv(b.z); p[r][7] = yuv(b.w);
    }
    if (format == 0u) {
        for (uint r = 0u; r < 2u; r++) {
            uint o = ((y + r) * w + x) / 2u;
            for (uint k = 0u; k < 4u; k++) {
                vec3 a = p[r][2u * k];
                vec3 b = p[r][2u * k + 1u];
                words[o + k] = pack4(q(a.x), q(mean2(a.y, b.y)), q(b.x), q(mean2(a.z, b.z)));
            }
        }
        return;
    }
    for (uint r = 0u; r < 2u; r++) {
        uint o = ((y + r) * w + x) / 4u;
        words[o] = pack4(q(p[r][0].x), q(p[r][1].x), q(p[r][2].x), q(p[r][3].x));
        words[o + 1u] = pack4(q(p[r][4].x), q(p[r][5].x), q(p[r][6].x), q(p[r][7].x));
    }
    uint cw = w / 2u;
    uint plane = cw * (pc.height / 2u);
    uint c = (w * pc.height + (y / 2u) * cw + x / 2u) / 4u;
    for (uint ch = 1u; ch < 3u; ch++) {
        uint b[4];
        for (uint k = 0u; k < 4u; k++) {
            b[k] = q(mean4(p[0][2u * k][ch], p[0][2u * k + 1u][ch], p[1][2u * k][ch],
                           p[1][2u * k + 1u][ch]));
        }
        words[c + (ch - 1u) * plane / 4u] = pack4(b[0], b[1], b[2], b[3]);
    }
}

uint yu12_byte(uint k) {
    uint w = pc.width;
    uint h = pc.height;
    uint luma = w * h;
    if (k < luma) {
        return q(yuv(pixel(k % w, k / w)).x);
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
    return q(mean4(yuv(pixel(x, y))[ch], yuv(pixel(x + 1u, y))[ch], yuv(pixel(x, y + 1u))[ch],
                   yuv(pixel(x + 1u, y + 1u))[ch]));
}

void main() {
    uint i = gl_GlobalInvocationID.y * pc.row_invocations + gl_GlobalInvocationID.x;
    if (i >= pc.count || gl_GlobalInvocationID.x >= pc.row_invocations) {
        return;
    }
    if ((pc.mode & 2u) != 0u) {
        uint blocks_per_row = pc.width / 8u;
        block((i % blocks_per_row) * 8u, (i / blocks_per_row) * 2u);
        return;
    }
    uint word;
    if ((pc.mode & 1u) == 0u) {
        // Word i is pixel pair i: Y0 U Y1 V.
        uint pairs = pc.width / 2u;
        uint x = (i % pairs) * 2u;
        uint y = i / pairs;
        vec3 a = yuv(pixel(x, y));
        vec3 b = yuv(pixel(x + 1u, y));
        word = pack4(q(a.x), q(mean2(a.y, b.y)), q(b.x), q(mean2(a.z, b.z)));
    } else {
        word = pack4(yu12_byte(i * 4u), yu12_byte(i * 4u + 1u), yu12_byte(i * 4u + 2u),
                     yu12_byte(i * 4u + 3u));
    }
    words[i] = word;
}
