#version 430
// Outline counting: positions only.
in vec3 in_position;
uniform mat4 u_modelview;
uniform mat4 u_proj;
void main() {
    gl_Position = u_proj * (u_modelview * vec4(in_position, 1.0));
}
