#version 430
// Mask-to-depth: masked pixels keep the fullscreen triangle's depth (far), the
// rest are discarded and keep the cleared depth (near), so a later pass drawn in
// between with an early depth test runs only on masked pixels.
uniform sampler2D u_count;
uniform float u_threshold;
void main() {
    if (texelFetch(u_count, ivec2(gl_FragCoord.xy), 0).r < u_threshold) discard;
}
