#version 450
// The pyramid's way down: each low-resolution pixel is the box mean of its
// f x f block of the picture (f = 2 or 4, clamped at the borders), rounded
// half up in integers as the CPU reference. Written twice: the guide the
// way up compares with, and the picture the scaled block filters in place.
layout(local_size_x = 16, local_size_y = 16) in;

layout(rgba8, binding = 0) uniform readonly image2D picture;
layout(rgba8, binding = 1) uniform writeonly image2D guide;
layout(rgba8, binding = 2) uniform writeonly image2D small;

layout(push_constant) uniform Params {
    ivec2 size;   // the picture's
    ivec2 small_size;
    int factor;
} pc;

void main() {
    ivec2 q = ivec2(gl_GlobalInvocationID.xy);
    if (q.x >= pc.small_size.x || q.y >= pc.small_size.y) {
        return;
    }
    uvec4 sum = uvec4(0u);
    for (int dy = 0; dy < pc.factor; dy++) {
        for (int dx = 0; dx < pc.factor; dx++) {
            ivec2 p = min(q * pc.factor + ivec2(dx, dy), pc.size - 1);
            sum += uvec4(round(imageLoad(picture, p) * 255.0));
        }
    }
    uint n = uint(pc.factor * pc.factor);
    vec4 o = vec4((sum + n / 2u) / n) / 255.0;
    imageStore(guide, q, o);
    imageStore(small, q, o);
}
