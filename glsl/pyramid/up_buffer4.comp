#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// up_buffer.glsl at a factor of 4.
#define FACTOR 4
#include "up_buffer.glsl"
