#version 450
#extension GL_GOOGLE_include_directive : require
#include "../include/object_api.glsl"
// Plain Phong, for comparison.
layout(location = 0) in vec3 v_normal;
layout(location = 1) in vec3 v_light;
layout(location = 2) in vec3 v_view;
layout(location = 3) in vec3 v_color;
layout(location = 4) in float v_gooch_t;
layout(location = 0) out vec4 o;
void main() {
    vec3 n = normalize(v_normal);
    vec3 l = normalize(v_light);
    float diffuse = max(dot(n, l), 0.0);
    vec3 r = reflect(-l, n);
    float spec = pow(max(dot(r, normalize(v_view)), 0.0), 32.0);
    o = vec4(min(v_color * (0.15 + 0.85 * diffuse) + 0.5 * spec, vec3(1.0)), 1.0);
}
