// Compute on ping-pong images, one pixel per invocation: the design for GPUs.
layout(local_size_x = 16, local_size_y = 16) in;
layout(set = 0, binding = 0) uniform sampler2D src;
// Format-less write (shaderStorageImageWriteWithoutFormat): one SPIR-V module
// serves rgba8 and rgba16f.
layout(set = 0, binding = 1) writeonly uniform image2D dst;

// The step's input (sampling filters that declare `original`).
layout(set = 0, binding = 2) uniform sampler2D orig;

vec4 fetch(ivec2 q) { return texelFetch(src, clamp(q, ivec2(0), pc.size - 1), 0); }

#ifdef NPR_SAMPLE
vec4 src_at(ivec2 q) { return fetch(q); }
vec4 orig_at(ivec2 q) { return texelFetch(orig, clamp(q, ivec2(0), pc.size - 1), 0); }
#include "../include/separable.glsl"
#endif

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (any(greaterThanEqual(p, pc.size))) {
        return;
    }
#ifdef NPR_SAMPLE
    vec4 o = npr_sample(p);
#else
    vec4 o = filter_pixel(p,
        fetch(p + ivec2(-1, -1)), fetch(p + ivec2(0, -1)), fetch(p + ivec2(1, -1)),
        fetch(p + ivec2(-1, 0)),  fetch(p),                fetch(p + ivec2(1, 0)),
        fetch(p + ivec2(-1, 1)),  fetch(p + ivec2(0, 1)),  fetch(p + ivec2(1, 1)));
#endif
    imageStore(dst, p, o);
}
