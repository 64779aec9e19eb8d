#version 430
// Baked self-occlusion: the side-car's `<mesh>_ao` surface (the source's welded
// geometry) with its own ray-traced accessibility per vertex, drawn over the
// G-buffer's depth like a decal (depth test <=, polygon offset, no depth writes).
in vec3 in_position;
in float in_ao;
uniform mat4 u_modelview;
uniform mat4 u_proj;
out float v_ao;
void main() {
    v_ao = in_ao;
    gl_Position = u_proj * (u_modelview * vec4(in_position, 1.0));
}
