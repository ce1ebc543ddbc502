// Difference of Gaussians, the 2006 form of xdog.glsl (Winnemoeller, Olsen
// and Gooch, "Real-Time Video Abstraction"): S = G_sigma - tau G_{k sigma}.
#define NPR_DOG
#include "xdog.glsl"
