#version 450
#extension GL_GOOGLE_include_directive : require
#include "../include/object_api.glsl"

layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec3 in_color;

// As in the thesis: light vector and normal in eye space, interpolated.
layout(location = 0) out vec3 v_normal;
layout(location = 1) out vec3 v_light;
layout(location = 2) out vec3 v_view;
layout(location = 3) out vec3 v_color;
layout(location = 4) out float v_gooch_t;

void main() {
    vec4 eye = u.modelview * vec4(in_position, 1.0);
    vec3 n = normalize(mat3(u.modelview) * in_normal);
    vec3 l = u.light_eye.xyz - eye.xyz;
    v_normal = n;
    v_light = l;
    v_view = -eye.xyz;
    v_color = in_color;
    // Gooch's t is computed per vertex in the thesis.
    v_gooch_t = (dot(normalize(l), n) + 1.0) * 0.5;
    vec4 clip = u.mvp * vec4(in_position, 1.0);
    gl_Position = vec4(clip.xy + draw.clip_offset * clip.w, clip.zw);
}
