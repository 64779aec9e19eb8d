#version 430
// One outline face crossed. The outlines are drawn once, two-sided, with ONE, ONE
// additive blending; the face's orientation gives the sign (u_back_sign for back
// faces, the opposite for front faces): zfail counts back faces +1 and front
// faces -1 behind the surface, zpass front faces +1 and back faces -1 in front.
// Counts are small whole numbers, exact in float whatever order they add in.
uniform float u_back_sign;
layout(location = 0) out float out_count;
void main() {
    out_count = gl_FrontFacing ? -u_back_sign : u_back_sign;
}
