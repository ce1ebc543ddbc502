// Per-frame object uniforms shared by the object shaders (std140).
layout(set = 0, binding = 0) uniform ObjectFrame {
    mat4 mvp;         // marker space -> clip
    mat4 modelview;   // marker space -> eye (uniform scale only)
    vec4 light_eye;   // point light position in eye space
    vec4 color1;      // toon band colours
    vec4 color2;
    vec4 warm;        // Gooch warm colour, w = diffuse_warm
    vec4 cool;        // Gooch cool colour, w = diffuse_cool
    vec4 outline;     // silhouette colour
} u;

// Silhouette fallback: a clip-space offset per draw (zero otherwise).
layout(push_constant) uniform ObjectDraw {
    vec2 clip_offset;
} draw;
