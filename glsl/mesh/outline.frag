#version 450
#extension GL_GOOGLE_include_directive : require
#include "../include/object_api.glsl"
// Silhouette pass: back faces in the outline colour (black).
layout(location = 0) out vec4 o;
void main() {
    o = vec4(u.outline.rgb, 1.0);
}
