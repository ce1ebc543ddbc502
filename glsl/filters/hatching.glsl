// Pencil hatching from a tonal art map made here (after Praun et al. 2001,
// "Real-Time Hatching"): `tones` nested layers of strokes, each darker tone
// adding one layer to the strokes of the lighter ones, so tone changes
// never make strokes jump. Layer k: strokes `spacing` pixels apart along
// `angle` (even layers) or across it (odd ones); layers 2-3 sit halfway
// between the lines of 0-1, layers 4+ turn by 45 degrees more. A stroke is
// a segment of pseudo-random length and gap with a slight wobble and a soft
// 1-2 pixel profile. Lab darkness (1 - L/100) to the power 1.5, times
// `tones`, says how many layers a pixel shows (mid tones stay airy); the
// last one fades in, so the tone is continuous. Ink is multiplied over the
// image, white or paper.
//
// With `flow = "tensor"` the strokes follow the edges: three passes of the
// structure tensor (glsl/include/tensor.glsl) give the edge direction phi
// where the structure is clear: doubled angles blended from `angle` to phi
// by smoothstep(0.3, 0.6, A) smoothstep(1e-4, 5e-4, l1 - l2) (measured on
// the demo frame: sensor noise A < 0.3, l1 - l2 < 1e-5; wood grain
// 2e-5 .. 2e-4; the edges of objects 5e-4 .. 3e-2), the result snapped
// to 12 directions 15 degrees apart, and each pixel shows the hatching of
// its nearest direction, the two cross-faded in the middle 30% between
// them: each pattern stays straight and unbroken (bending one frame
// through varying angles shears it to noise), strokes turn with the edges.
#define NPR_SAMPLE
#include "../include/color.glsl"
#include "../include/tensor.glsl"

float stroke_hash(int a, int b, uint seed) {
    return float(npr_hash(uvec2(uint(a) + seed * 1013u, uint(b) + seed * 7919u)) >> 8u)
         * (1.0 / 16777215.0);
}

// Ink of layer k at p (0..1).
float hatch_layer(ivec2 p, int k, float angle, float spacing) {
    float a = radians(angle + (k % 2 == 1 ? 90.0 : 0.0) + (k >= 4 ? 45.0 : 0.0));
    vec2 cs = vec2(cos(a), sin(a));
    vec2 x = vec2(p) + 0.5;
    // u along the strokes, v across.
    float u = cs.x * x.x + cs.y * x.y;
    float v = -cs.y * x.x + cs.x * x.y;
    float s = spacing;
    // Layers 2-3 sit between the lines of 0-1.
    float shift = (k == 2 || k == 3) ? 0.5 * spacing : 0.0;
    float line = floor((v - shift) / s);
    float len = 6.0 * spacing;
    int j = int(line);
    float start = stroke_hash(j, k, 1u) * len;
    float seg = floor((u + start) / len);
    int n = int(seg);
    float along = (u + start) - seg * len;
    // A gap of 10-35% at the end of each segment.
    float gap = len * (0.1 + 0.25 * stroke_hash(j, n + 31 * k, 2u));
    if (along > len - gap) {
        return 0.0;
    }
    float t = along / (len - gap);
    float wobble = (stroke_hash(j, n, 3u + uint(k)) - 0.5) * 0.3 * s * (t - 0.5);
    float centre = (line + 0.5) * s + shift + wobble;
    float width = 0.9 + 0.6 * stroke_hash(j, n, 4u + uint(k));
    // Pressure: strokes start and end lighter.
    float pressure = 0.55 + 0.45 * sin(3.14159265 * t);
    return pressure * clamp(width * 0.5 + 0.5 - abs(v - centre), 0.0, 1.0);
}

// Light (1: none) of the first `level` layers at p.
float hatch_light(ivec2 p, float level, float angle, float spacing) {
    float light = 1.0;
    for (int k = 0; k < 8; k++) {
        float show = clamp(level - float(k), 0.0, 1.0);
        if (show <= 0.0) {
            break;
        }
        light *= 1.0 - 0.8 * show * hatch_layer(p, k, angle, spacing);
    }
    return light;
}

vec4 filter_sample(ivec2 p) {
    float angle = P(0);
    float spacing = P(1);
    float tones = P(2);
    // NPR_VARIANT is flow + 2 * background (registry: variant_by): the
    // paper's noise only in the pipelines that draw on paper.
    int background = NPR_VARIANT / 2;
    bool flow = NPR_VARIANT % 2 != 0;
    float sigma_t = P(5);
    if (flow && NPR_SUBPASS < 2) {
        return tensor_passes01(p, sigma_t);
    }
    if (flow && NPR_SUBPASS == 2) {
        vec3 f = tensor_flow(tensor_smooth(p, ivec2(0, 1), sigma_t));
        float follow = smoothstep(0.3, 0.6, f.y) * smoothstep(1e-4, 5e-4, f.z);
        return vec4(tensor_phi_encode(f.x), npr_encode16(follow));
    }
    // One pass without flow: its input is src_at (orig_at is not copied).
    vec4 c = flow ? orig_at(p) : src_at(p);
    float dark = 1.0 - clamp(npr_lightness(c.rgb) * 0.01, 0.0, 1.0);
    float level = pow(dark, 1.5) * tones;
    float light;
    if (!flow) {
        light = hatch_light(p, level, angle, spacing);
    } else {
        vec4 tf = src_at(p);
        float phi = tensor_phi_decode(tf.xy);
        float w = npr_decode16(tf.zw);
        float a2 = radians(2.0 * angle);
        vec2 d = mix(vec2(cos(a2), sin(a2)), vec2(cos(2.0 * phi), sin(2.0 * phi)), w);
        float dir = degrees(0.5 * atan(d.y, d.x)) / 15.0;
        float b0 = floor(dir);
        float blend = smoothstep(0.35, 0.65, dir - b0);
        light = blend < 1.0 ? hatch_light(p, level, 15.0 * b0, spacing) : 1.0;
        if (blend > 0.0) {
            light = mix(light, hatch_light(p, level, 15.0 * (b0 + 1.0), spacing), blend);
        }
    }
    vec3 base = background == 0 ? c.rgb : background == 1 ? vec3(1.0) : npr_paper(p);
    return vec4(base * light, c.a);
}
