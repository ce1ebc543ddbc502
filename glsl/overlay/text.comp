#version 450
// The live overlay (help, timings, camera messages) drawn into the frame's
// picture on the GPU: a box darkened to a quarter, with 8x8 bitmap glyphs
// scaled by `scale` in white. Operation for operation the CPU reference
// `live::overlay::draw_box` (integer quarter, same glyph placement), so the
// bytes match; one invocation per pixel of the box.
layout(local_size_x = 16, local_size_y = 16) in;

layout(rgba8, binding = 0) uniform image2D picture;
// font: 128 glyphs of 8 rows, one byte per row (bit 0 leftmost), 4 rows per
// word; chars: the box's lines, `cols` characters each, 0 past a line's end.
layout(std430, binding = 1) readonly buffer Text {
    uint font[256];
    uint chars[];
};

layout(push_constant) uniform Box {
    uint y0;
    uint w;
    uint h;
    uint scale;
    uint lines;
    uint cols;
    // Index of the box's first character in `chars`.
    uint first;
} pc;

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= pc.w || p.y >= pc.h) {
        return;
    }
    ivec2 at = ivec2(p.x, pc.y0 + p.y);
    vec4 c = imageLoad(picture, at);
    vec3 rgb = vec3(uvec3(round(c.rgb * 255.0)) / 4u) / 255.0;
    uint s = pc.scale;
    int tx = int(p.x) - int(4u * s);
    int ty = int(p.y) - int(3u * s);
    if (tx >= 0 && ty >= 0) {
        uint line = uint(ty) / (10u * s);
        uint ry = uint(ty) % (10u * s);
        uint k = uint(tx) / (8u * s);
        uint rx = uint(tx) % (8u * s);
        if (line < pc.lines && k < pc.cols && ry < 8u * s) {
            uint ch = chars[pc.first + line * pc.cols + k] & 127u;
            uint row = ry / s;
            uint bits = (font[ch * 2u + row / 4u] >> ((row % 4u) * 8u)) & 0xffu;
            if (((bits >> (rx / s)) & 1u) != 0u) {
                rgb = vec3(1.0);
            }
        }
    }
    imageStore(picture, at, vec4(rgb, c.a));
}
