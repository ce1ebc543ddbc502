// The thesis' approach done well: a full-screen triangle per pass, the same
// filter body, rendering straight into the other ping-pong image.
layout(set = 0, binding = 0) uniform sampler2D src;
layout(location = 0) out vec4 frag_colour;

// The step's input (sampling filters that declare `original`).
layout(set = 0, binding = 1) uniform sampler2D orig;

vec4 fetch(ivec2 q) { return texelFetch(src, clamp(q, ivec2(0), pc.size - 1), 0); }

#ifdef NPR_SAMPLE
vec4 src_at(ivec2 q) { return fetch(q); }
vec4 orig_at(ivec2 q) { return texelFetch(orig, clamp(q, ivec2(0), pc.size - 1), 0); }
#include "../include/separable.glsl"
#endif

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
#ifdef NPR_SAMPLE
    frag_colour = npr_sample(p);
#else
    frag_colour = filter_pixel(p,
        fetch(p + ivec2(-1, -1)), fetch(p + ivec2(0, -1)), fetch(p + ivec2(1, -1)),
        fetch(p + ivec2(-1, 0)),  fetch(p),                fetch(p + ivec2(1, 0)),
        fetch(p + ivec2(-1, 1)),  fetch(p + ivec2(0, 1)),  fetch(p + ivec2(1, 1)));
#endif
}
