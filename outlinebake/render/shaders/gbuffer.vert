#version 430
// G-buffer: view-space position and face normal of the source meshes.
// Vertices are relative to the mesh centre; u_modelview folds the centre, the
// node transform and the camera together in float64 on the CPU, so a scene far
// from the origin keeps its precision (camera-relative rendering).
in vec3 in_position;
in vec3 in_normal;
uniform mat4 u_modelview;
uniform mat3 u_normal_matrix;
uniform mat4 u_proj;
out vec3 v_position;
out vec3 v_normal;
void main() {
    vec4 p = u_modelview * vec4(in_position, 1.0);
    v_position = p.xyz;
    v_normal = u_normal_matrix * in_normal;
    gl_Position = u_proj * p;
}
