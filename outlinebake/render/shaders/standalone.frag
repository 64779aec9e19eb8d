#version 430
// Stand-alone mode (paper, Section 5): the mask itself as AO, before the blur.
uniform sampler2D u_count;
uniform sampler2D u_position;
uniform float u_threshold;
uniform float u_strength;
layout(location = 0) out float out_ao;
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    bool masked = texelFetch(u_position, px, 0).w != 0.0
                  && texelFetch(u_count, px, 0).r >= u_threshold;
    out_ao = masked ? 1.0 - u_strength : 1.0;
}
