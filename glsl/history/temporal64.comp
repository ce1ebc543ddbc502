#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#extension GL_ARB_gpu_shader_int64 : require
// temporal.glsl storing a history pixel as one 64-bit component.
#define NPR_INT64
#include "temporal.glsl"
