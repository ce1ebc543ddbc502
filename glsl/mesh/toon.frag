#version 450
#extension GL_GOOGLE_include_directive : require
#include "../include/object_api.glsl"
// Thesis toon shader: bands by I = max(N.L, 0).
layout(location = 0) in vec3 v_normal;
layout(location = 1) in vec3 v_light;
layout(location = 2) in vec3 v_view;
layout(location = 3) in vec3 v_color;
layout(location = 4) in float v_gooch_t;
layout(location = 0) out vec4 o;
void main() {
    float i = max(dot(normalize(v_light), normalize(v_normal)), 0.0);
    vec3 c = vec3(0.0);
    if (i > 0.98) {
        c = vec3(0.8);
    } else if (i > 0.5) {
        c = u.color1.rgb;
    } else if (i > 0.25) {
        c = u.color2.rgb;
    }
    o = vec4(c, 1.0);
}
