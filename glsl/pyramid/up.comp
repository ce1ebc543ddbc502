#version 450
// The pyramid's way up: joint bilateral upsampling (Kopf et al. 2007) in
// its four-tap real-time form. A full-resolution pixel takes the filtered
// low-resolution pixels of the 2x2 cell around its position, weighted
// bilinearly times a range Gaussian of the difference between its own
// colour (the full-resolution input: the guide) and the low-resolution
// input there (sigma 0.08 of full scale): edges of the full frame stay where
// they were. A small floor on the range weight falls back to bilinear
// interpolation where no tap resembles the pixel (detail thinner than a
// low-resolution pixel). In place: each invocation reads and writes only
// its own pixel of the picture.
layout(local_size_x = 16, local_size_y = 16) in;

layout(rgba8, binding = 0) uniform image2D picture;
layout(rgba8, binding = 1) uniform readonly image2D guide;
layout(rgba8, binding = 2) uniform readonly image2D small;

layout(push_constant) uniform Params {
    ivec2 size;
    ivec2 small_size;
    int factor;
} pc;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    if (p.x >= pc.size.x || p.y >= pc.size.y) {
        return;
    }
    vec4 g = imageLoad(picture, p);
    vec2 u = (vec2(p) + 0.5) / float(pc.factor) - 0.5;
    vec2 c = floor(u);
    vec2 f = u - c;
    vec3 sum = vec3(0.0);
    float wsum = 0.0;
    for (int k = 0; k < 4; k++) {
        ivec2 o = ivec2(k & 1, k >> 1);
        ivec2 q = clamp(ivec2(c) + o, ivec2(0), pc.small_size - 1);
        vec2 b = mix(1.0 - f, f, vec2(o));
        vec3 e = imageLoad(guide, q).rgb - g.rgb;
        float wr = exp(-dot(e, e) * (1.0 / (2.0 * 0.08 * 0.08))) + 1e-4;
        float w = b.x * b.y * wr;
        sum += w * imageLoad(small, q).rgb;
        wsum += w;
    }
    imageStore(picture, p, vec4(sum / wsum, g.a));
}
