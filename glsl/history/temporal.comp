#version 450
// Temporal coherence: a stylized frame is blended with the previous output
// where the chain's input has not changed, and follows the new frame where
// it has. Noise on a still camera flickers ink and bands from frame to frame;
// moving objects must leave no trail.
//
// The change is the 3x3 mean of (input - input history), largest channel:
// a mean of differences cancels sensor noise (a third of its sigma) but not
// a real change. w = strength * (1 - smoothstep(threshold / 2, threshold,
// change)) is the history's weight; the output and the input history both
// become mix(new, history, w), so where w stays high the pair is a running
// average and a slow drift (exposure) is followed, not frozen.
//
// The input history is read at neighbours, so it is double-buffered by
// frame parity (read one, write the other); the output history is read and
// written only at its own pixel. Histories are rgba16f: a running average
// in 8 bits would stall a level or two off.
layout(local_size_x = 16, local_size_y = 16) in;

layout(rgba8, binding = 0) uniform image2D picture;
layout(rgba8, binding = 1) uniform readonly image2D chain_input;
layout(rgba16f, binding = 2) uniform readonly image2D input_history;
layout(rgba16f, binding = 3) uniform writeonly image2D input_history_next;
layout(rgba16f, binding = 4) uniform image2D output_history;

layout(push_constant) uniform Params {
    ivec2 size;
    // 0 on the first frame (and after a resize): no history yet.
    int primed;
    float strength;
    float threshold;
} pc;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (p.x >= pc.size.x || p.y >= pc.size.y) {
        return;
    }
    vec4 now = imageLoad(picture, p);
    vec3 seen = imageLoad(chain_input, p).rgb;
    if (pc.primed == 0) {
        imageStore(input_history_next, p, vec4(seen, 1.0));
        imageStore(output_history, p, now);
        return;
    }
    vec3 d = vec3(0.0);
    for (int dy = -1; dy <= 1; dy++) {
        for (int dx = -1; dx <= 1; dx++) {
            ivec2 q = clamp(p + ivec2(dx, dy), ivec2(0), pc.size - 1);
            d += imageLoad(chain_input, q).rgb - imageLoad(input_history, q).rgb;
        }
    }
    d = abs(d) * (1.0 / 9.0);
    float change = max(d.r, max(d.g, d.b));
    float w = pc.strength * (1.0 - smoothstep(0.5 * pc.threshold, pc.threshold, change));
    vec4 kept = imageLoad(output_history, p);
    vec4 o = vec4(mix(now.rgb, kept.rgb, w), now.a);
    imageStore(picture, p, o);
    imageStore(output_history, p, o);
    imageStore(input_history_next, p, vec4(mix(seen, imageLoad(input_history, p).rgb, w), 1.0));
}
