#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
// temporal.glsl for devices without 64-bit integers.
#include "temporal.glsl"
