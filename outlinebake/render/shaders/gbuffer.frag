#version 430
in vec3 v_position;
in vec3 v_normal;
layout(location = 0) out vec4 out_position;  // view space xyz, w = 1 where a surface is
layout(location = 1) out vec4 out_normal;    // view space unit normal, facing the camera
layout(location = 2) out float out_count;    // the count before the outlines are drawn
uniform float u_count;
void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;  // open and two-sided surfaces face the camera
    out_position = vec4(v_position, 1.0);
    out_normal = vec4(n, 0.0);
    out_count = u_count;
}
