#version 450
#extension GL_EXT_control_flow_attributes : require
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
// One invocation does a row of SW pixels: the 3x3 sums share the
// (SW + 2) x 3 differences it loads once (image loads are what lavapipe
// makes expensive), added in the per-pixel order (dy, then dx).
layout(local_size_x = 16, local_size_y = 16) in;
const int SW = 8;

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
    ivec2 o = ivec2(gl_GlobalInvocationID.xy) * ivec2(SW, 1);
    if (o.x >= pc.size.x || o.y >= pc.size.y) {
        return;
    }
    if (pc.primed == 0) {
        for (int k = 0; k < SW; k++) {
            ivec2 p = o + ivec2(k, 0);
            if (p.x < pc.size.x) {
                imageStore(input_history_next, p, vec4(imageLoad(chain_input, p).rgb, 1.0));
                imageStore(output_history, p, imageLoad(picture, p));
            }
        }
        return;
    }
    // diff[dy + 1][i]: input - history at (o.x - 1 + i, o.y + dy), clamped.
    vec3 diff[3][SW + 2];
    vec3 hist[SW];
    vec3 seen_row[SW];
    [[unroll]] for (int dy = -1; dy <= 1; dy++) {
        int y = clamp(o.y + dy, 0, pc.size.y - 1);
        [[unroll]] for (int i = 0; i < SW + 2; i++) {
            ivec2 q = ivec2(clamp(o.x - 1 + i, 0, pc.size.x - 1), y);
            vec3 h = imageLoad(input_history, q).rgb;
            vec3 c = imageLoad(chain_input, q).rgb;
            diff[dy + 1][i] = c - h;
            if (dy == 0 && i >= 1 && i <= SW) {
                hist[i - 1] = h;
                seen_row[i - 1] = c;
            }
        }
    }
    [[unroll]] for (int k = 0; k < SW; k++) {
        ivec2 p = o + ivec2(k, 0);
        if (p.x >= pc.size.x) {
            break;
        }
        vec3 d = vec3(0.0);
        [[unroll]] for (int dy = 0; dy < 3; dy++) {
            [[unroll]] for (int dx = 0; dx < 3; dx++) {
                d += diff[dy][k + dx];
            }
        }
        d = abs(d) * (1.0 / 9.0);
        float change = max(d.r, max(d.g, d.b));
        float w = pc.strength * (1.0 - smoothstep(0.5 * pc.threshold, pc.threshold, change));
        vec4 now = imageLoad(picture, p);
        vec3 seen = seen_row[k];
        vec4 kept = imageLoad(output_history, p);
        vec4 out_px = vec4(mix(now.rgb, kept.rgb, w), now.a);
        imageStore(picture, p, out_px);
        imageStore(output_history, p, out_px);
        imageStore(input_history_next, p, vec4(mix(seen, hist[k], w), 1.0));
    }
}
