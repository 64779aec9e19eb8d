#version 430
// One outline face crossed; the blend equation (add / reverse subtract) gives the sign.
layout(location = 0) out float out_count;
void main() {
    out_count = 1.0;
}
