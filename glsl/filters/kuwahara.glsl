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
// The tensor passes are glsl/include/tensor.glsl's.
#define NPR_SAMPLE
// Up to (2 radius + 1)(4 radius + 1) taps a pixel (1225 at radius 12, the
// ellipse at its longest): 4 rows of 8 pixels per invocation on packed
// buffers keep them under lavapipe's 65535 loop iterations (buffer_io.glsl).
#define NPR_ROWS 4
#include "../include/color.glsl"
#include "../include/tensor.glsl"

// The 8 sector weights of the tap at v (|v|^2 = rr) on the unit disc,
// each times the radial Gaussian (sigma 0.8) over their sum.
void kuwahara_weights(vec2 v, float rr, float zeta, float eta, out float w[8]) {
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
    float g = exp(-0.78125 * rr) / sum;
    for (int k = 0; k < 8; k++) {
        w[k] *= g;
    }
}

vec4 kuwahara(ivec2 p) {
    float radius = P(0);
    float q = P(1);
    float alpha = P(2);
    vec4 tf = src_at(p);
    float phi = tensor_phi_decode(tf.xy);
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
    // The centre, then the taps at d and -d together: on the unit disc -d
    // is -v, and sector k of -v is sector k + 4 of v, so the weights are
    // computed once for both.
    vec4 m[8];
    vec3 s[8];
    float w[8];
    kuwahara_weights(vec2(0.0), 0.0, zeta, eta, w);
    vec3 c0 = orig_at(p).rgb;
    for (int k = 0; k < 8; k++) {
        m[k] = vec4(c0 * w[k], w[k]);
        s[k] = c0 * c0 * w[k];
    }
    for (int j = 0; j <= my; j++) {
        for (int i = j == 0 ? 1 : -mx; i <= mx; i++) {
            vec2 d = vec2(float(i), float(j));
            vec2 v = vec2((cp * d.x + sp * d.y) / a, (-sp * d.x + cp * d.y) / b);
            float rr = dot(v, v);
            if (rr > 1.0) {
                continue;
            }
            vec3 ca = orig_at(p + ivec2(i, j)).rgb;
            vec3 cb = orig_at(p - ivec2(i, j)).rgb;
            kuwahara_weights(v, rr, zeta, eta, w);
            vec3 ca2 = ca * ca;
            vec3 cb2 = cb * cb;
            for (int k = 0; k < 4; k++) {
                float wa = w[k];
                float wb = w[k + 4];
                m[k] += vec4(ca * wa + cb * wb, wa + wb);
                s[k] += ca2 * wa + cb2 * wb;
                m[k + 4] += vec4(ca * wb + cb * wa, wa + wb);
                s[k + 4] += ca2 * wb + cb2 * wa;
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
    if (NPR_SUBPASS < 2) {
        return tensor_passes01(p, sigma_t);
    }
    if (NPR_SUBPASS == 2) {
        vec3 f = tensor_flow(tensor_smooth(p, ivec2(0, 1), sigma_t));
        return vec4(tensor_phi_encode(f.x), npr_encode16(f.y));
    }
    return kuwahara(p);
}
