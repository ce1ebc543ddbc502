#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// down_buffer.glsl at a factor of 2.
#define FACTOR 2
#include "down_buffer.glsl"
