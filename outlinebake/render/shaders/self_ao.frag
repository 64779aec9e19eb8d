#version 430
// Where the surface's own baked accessibility is below u_below, add 2 to the count
// (ONE, ONE blending): the pixel is masked whatever the outlines add. The second
// target records what this pass added (verify's geometric check takes it out).
in float v_ao;
uniform float u_below;
layout(location = 0) out float out_count;
layout(location = 1) out float out_self;
void main() {
    if (v_ao >= u_below) discard;
    out_count = 2.0;
    out_self = 2.0;
}
