#version 450
// A history pass: the picture becomes the mean of itself and the previous
// frame's output (kept across frames in `history`), and that mean is the
// next frame's history. The smallest pass that reads an image written by
// another frame (another frame slot, possibly still in flight), so the
// frame recorder's cross-frame barriers are exercised; the base of
// temporal effects. Integer mean, as the CPU reference.
layout(local_size_x = 16, local_size_y = 16) in;

layout(rgba8, binding = 0) uniform image2D picture;
layout(rgba8, binding = 1) uniform image2D history;

layout(push_constant) uniform Params {
    uint width;
    uint height;
    // 0 on the first frame (no history yet: the picture is kept).
    uint has_history;
} pc;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (p.x >= int(pc.width) || p.y >= int(pc.height)) {
        return;
    }
    uvec4 a = uvec4(round(imageLoad(picture, p) * 255.0));
    uvec4 b = pc.has_history != 0u ? uvec4(round(imageLoad(history, p) * 255.0)) : a;
    vec4 o = vec4((a + b) / 2u) / 255.0;
    imageStore(picture, p, o);
    imageStore(history, p, o);
}
