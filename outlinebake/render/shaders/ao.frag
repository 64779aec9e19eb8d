#version 430
// AO in a fragment shader. With the mask in the depth buffer and an early depth
// test, unmasked pixels never run this shader (the target is cleared to 1).
layout(early_fragment_tests) in;
#include "alchemy.glsl"
layout(location = 0) out float out_ao;
void main() {
    out_ao = alchemy_ao(ivec2(gl_FragCoord.xy));
}
