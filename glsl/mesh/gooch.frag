#version 450
#extension GL_GOOGLE_include_directive : require
#include "../include/object_api.glsl"
// Thesis Gooch shader: cool-to-warm by per-vertex t, specular exponent 32;
// the surface colour is the model's base colour.
layout(location = 0) in vec3 v_normal;
layout(location = 1) in vec3 v_light;
layout(location = 2) in vec3 v_view;
layout(location = 3) in vec3 v_color;
layout(location = 4) in float v_gooch_t;
layout(location = 0) out vec4 o;
void main() {
    vec3 cool = min(u.cool.rgb + u.cool.w * v_color, vec3(1.0));
    vec3 warm = min(u.warm.rgb + u.warm.w * v_color, vec3(1.0));
    vec3 colour = mix(cool, warm, v_gooch_t);
    vec3 r = reflect(-normalize(v_light), normalize(v_normal));
    float spec = pow(max(dot(normalize(r), normalize(v_view)), 0.0), 32.0);
    o = vec4(min(colour + spec, vec3(1.0)), 1.0);
}
