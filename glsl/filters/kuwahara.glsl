// Anisotropic Kuwahara filter (Kyprianidis, Kang and Doellner 2009), with
// the polynomial sector weights of Kyprianidis, Semmo, Kang and Doellner
// 2010 (no weight texture). Per iteration:
// - pass 0: the structure tensor (E, G, F) = (u.u, v.v, u.v) of the RGB
//   Sobel derivatives u, v (each / 4);
// - passes 1, 2: its Gaussian smoothing (sigma_t), x then y; pass 2 ends
//   with the eigen-analysis: the direction phi of least change (along the
//   edges) and the anisotropy A = (l1 - l2) / (l1 + l2);
// - pass 3: the filter. The disc of `radius` becomes an ellipse along phi,
//   a = radius (alpha + A) / alpha and b = radius alpha / (alpha + A)
//   (each clamped to [0.1, 2] radius); its 8 sectors' weighted means and
//   variances are blended with weights 1 / (1 + (255 sigma^2)^(q / 2)):
//   the flattest sector wins, so regions flatten and edges stay.
// Between passes the tensor travels in 32 bits: sqrt-companded E, G (11
// bits each) and F (10 bits, signed), exact through any target format.
#define NPR_SAMPLE
#include "../include/color.glsl"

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

vec4 structure_tensor(ivec2 p) {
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

vec4 smooth_tensor(ivec2 p, ivec2 dir, float sigma) {
    int r = min(int(ceil(2.0 * sigma)), 10);
    float k = -0.5 / (sigma * sigma);
    vec3 sum = tensor_decode(src_at(p));
    float wsum = 1.0;
    for (int i = 1; i <= r; i++) {
        float w = exp(k * float(i * i));
        sum += w * (tensor_decode(src_at(p - dir * i)) + tensor_decode(src_at(p + dir * i)));
        wsum += 2.0 * w;
    }
    vec3 g = sum / wsum;
    if (dir.y == 0) {
        return tensor_encode(g);
    }
    // Eigen-analysis of [[E, F], [F, G]]: the minor eigenvector is the
    // direction along the edges.
    float root = sqrt((g.y - g.x) * (g.y - g.x) + 4.0 * g.z * g.z);
    float l1 = 0.5 * (g.x + g.y + root);
    float l2 = 0.5 * (g.x + g.y - root);
    vec2 t = vec2(l1 - g.x, -g.z);
    float phi = dot(t, t) > 0.0 ? atan(t.y, t.x) : 1.5707963;
    float a = l1 + l2 > 0.0 ? (l1 - l2) / (l1 + l2) : 0.0;
    return vec4(npr_encode16(phi * (0.5 / 3.14159265) + 0.5), npr_encode16(a));
}

vec4 kuwahara(ivec2 p) {
    float radius = P(0);
    float q = P(1);
    float alpha = P(2);
    vec4 tf = src_at(p);
    float phi = (npr_decode16(tf.xy) - 0.5) * (2.0 * 3.14159265);
    float an = npr_decode16(tf.zw);
    float a = radius * clamp((alpha + an) / alpha, 0.1, 2.0);
    float b = radius * clamp(alpha / (alpha + an), 0.1, 2.0);
    float cp = cos(phi);
    float sp = sin(phi);
    int mx = int(sqrt(a * a * cp * cp + b * b * sp * sp));
    int my = int(sqrt(a * a * sp * sp + b * b * cp * cp));
    // Sector polynomials on the unit disc: zeta sets their overlap at the
    // centre, eta puts their zeros on the sector boundaries (pi / 8).
    float zeta = 2.0 / radius;
    float eta = (zeta + cos(3.14159265 / 8.0)) / (sin(3.14159265 / 8.0) * sin(3.14159265 / 8.0));
    vec4 m[8];
    vec3 s[8];
    for (int k = 0; k < 8; k++) {
        m[k] = vec4(0.0);
        s[k] = vec3(0.0);
    }
    for (int j = -my; j <= my; j++) {
        for (int i = -mx; i <= mx; i++) {
            vec2 d = vec2(float(i), float(j));
            vec2 v = vec2((cp * d.x + sp * d.y) / a, (-sp * d.x + cp * d.y) / b);
            float rr = dot(v, v);
            if (rr > 1.0) {
                continue;
            }
            vec3 c = orig_at(p + ivec2(i, j)).rgb;
            float w[8];
            float vxx = zeta - eta * v.x * v.x;
            float vyy = zeta - eta * v.y * v.y;
            w[0] = max(0.0, v.y + vxx);
            w[2] = max(0.0, -v.x + vyy);
            w[4] = max(0.0, -v.y + vxx);
            w[6] = max(0.0, v.x + vyy);
            vec2 v2 = 0.70710678 * vec2(v.x - v.y, v.x + v.y);
            vxx = zeta - eta * v2.x * v2.x;
            vyy = zeta - eta * v2.y * v2.y;
            w[1] = max(0.0, v2.y + vxx);
            w[3] = max(0.0, -v2.x + vyy);
            w[5] = max(0.0, -v2.y + vxx);
            w[7] = max(0.0, v2.x + vyy);
            float sum = 0.0;
            for (int k = 0; k < 8; k++) {
                w[k] *= w[k];
                sum += w[k];
            }
            // Radial falloff: a Gaussian of sigma 0.8 radius.
            float g = exp(-0.78125 * rr) / sum;
            for (int k = 0; k < 8; k++) {
                float wk = w[k] * g;
                m[k] += vec4(c * wk, wk);
                s[k] += c * c * wk;
            }
        }
    }
    vec4 o = vec4(0.0);
    for (int k = 0; k < 8; k++) {
        vec3 mean = m[k].rgb / m[k].w;
        vec3 var = abs(s[k] / m[k].w - mean * mean);
        float w = 1.0 / (1.0 + pow(255.0 * (var.r + var.g + var.b), 0.5 * q));
        o += vec4(mean * w, w);
    }
    return vec4(o.rgb / o.w, orig_at(p).a);
}

vec4 filter_sample(ivec2 p) {
    float sigma_t = P(3);
    if (pc.subpass == 0) {
        return structure_tensor(p);
    }
    if (pc.subpass == 1) {
        return smooth_tensor(p, ivec2(1, 0), sigma_t);
    }
    if (pc.subpass == 2) {
        return smooth_tensor(p, ivec2(0, 1), sigma_t);
    }
    return kuwahara(p);
}
