#version 430
// One triangle that covers the viewport; u_depth places it (mask-to-depth strategy).
uniform float u_depth;
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, u_depth, 1.0);
}
