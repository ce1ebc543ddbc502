// The smoothed structure tensor, shared by the filters that follow the
// image's structure (kuwahara, the flow-guided DoG lines, hatching along
// edges). Three passes of a sampling filter with `original`:
// - tensor_pass0: (E, G, F) = (u.u, v.v, u.v) of the RGB Sobel derivatives
//   u, v (each / 4) of the iteration's input;
// - tensor_smooth x, then y (Gaussian, sigma_t, radius <= 10);
// - tensor_flow on the result: the direction phi of least change (along
//   the edges), the anisotropy A = (l1 - l2) / (l1 + l2) and l1 - l2.
// Between passes the tensor travels in 32 bits: sqrt-companded E, G (11
// bits each) and F (10 bits, signed), exact through any target format.
// After the y pass, phi is stored at 16 bits as (phi / 2 pi + 0.5).

vec4 tensor_encode(vec3 egf) {
    uint e = uint(round(sqrt(clamp(egf.x / 3.0, 0.0, 1.0)) * 2047.0));
    uint g = uint(round(sqrt(clamp(egf.y / 3.0, 0.0, 1.0)) * 2047.0));
    float f = sign(egf.z) * sqrt(clamp(abs(egf.z) / 3.0, 0.0, 1.0));
    uint fq = uint(round((f * 0.5 + 0.5) * 1023.0));
    uint bits = e | (g << 11) | (fq << 22);
    return vec4(uvec4(bits, bits >> 8, bits >> 16, bits >> 24) & 255u) * (1.0 / 255.0);
}

vec3 tensor_decode(vec4 c) {
    uvec4 b = uvec4(round(c * 255.0));
    uint bits = b.x | (b.y << 8) | (b.z << 16) | (b.w << 24);
    float e = float(bits & 2047u) / 2047.0;
    float g = float((bits >> 11) & 2047u) / 2047.0;
    float f = float(bits >> 22) / 1023.0 * 2.0 - 1.0;
    return vec3(3.0 * e * e, 3.0 * g * g, 3.0 * sign(f) * f * f);
}

vec4 tensor_pass0(ivec2 p) {
    vec3 tl = orig_at(p + ivec2(-1, -1)).rgb;
    vec3 t = orig_at(p + ivec2(0, -1)).rgb;
    vec3 tr = orig_at(p + ivec2(1, -1)).rgb;
    vec3 l = orig_at(p + ivec2(-1, 0)).rgb;
    vec3 r = orig_at(p + ivec2(1, 0)).rgb;
    vec3 bl = orig_at(p + ivec2(-1, 1)).rgb;
    vec3 b = orig_at(p + ivec2(0, 1)).rgb;
    vec3 br = orig_at(p + ivec2(1, 1)).rgb;
    vec3 u = ((tr + 2.0 * r + br) - (tl + 2.0 * l + bl)) * 0.25;
    vec3 v = ((bl + 2.0 * b + br) - (tl + 2.0 * t + tr)) * 0.25;
    return tensor_encode(vec3(dot(u, u), dot(v, v), dot(u, v)));
}

vec3 tensor_smooth(ivec2 p, ivec2 dir, float sigma) {
    int r = min(int(ceil(2.0 * sigma)), 10);
    float k = -0.5 / (sigma * sigma);
    vec3 sum = tensor_decode(src_at(p));
    float wsum = 1.0;
    for (int i = 1; i <= r; i++) {
        float w = exp(k * float(i * i));
        sum += w * (tensor_decode(src_at(p - dir * i)) + tensor_decode(src_at(p + dir * i)));
        wsum += 2.0 * w;
    }
    return sum / wsum;
}

// (phi, A, l1 - l2) of a smoothed tensor: the minor eigenvector of
// [[E, F], [F, G]] is the direction along the edges; l1 - l2 the squared
// strength of the oriented structure.
vec3 tensor_flow(vec3 g) {
    float root = sqrt((g.y - g.x) * (g.y - g.x) + 4.0 * g.z * g.z);
    float l1 = 0.5 * (g.x + g.y + root);
    float l2 = 0.5 * (g.x + g.y - root);
    vec2 t = vec2(l1 - g.x, -g.z);
    float phi = dot(t, t) > 0.0 ? atan(t.y, t.x) : 1.5707963;
    float a = l1 + l2 > 0.0 ? (l1 - l2) / (l1 + l2) : 0.0;
    return vec3(phi, a, l1 - l2);
}

vec2 tensor_phi_encode(float phi) {
    return npr_encode16(phi * (0.5 / 3.14159265) + 0.5);
}

float tensor_phi_decode(vec2 e) {
    return (npr_decode16(e) - 0.5) * (2.0 * 3.14159265);
}

// Passes 0 and 1 of an iteration (the y pass is the caller's:
// tensor_flow(tensor_smooth(p, ivec2(0, 1), sigma_t)), packed as it needs).
vec4 tensor_passes01(ivec2 p, float sigma_t) {
    if (NPR_SUBPASS == 0) {
        return tensor_pass0(p);
    }
    return tensor_encode(tensor_smooth(p, ivec2(1, 0), sigma_t));
}
