#version 430
// Separable depth-aware (bilateral) blur of an AO image; u_direction picks the axis.
uniform sampler2D u_input;
uniform sampler2D u_position;
uniform ivec2 u_direction;
uniform int u_blur_radius;
uniform float u_blur_sigma;
uniform float u_depth_scale;   // view-space depth difference that halves a weight
layout(location = 0) out float out_ao;
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    ivec2 size = textureSize(u_input, 0);
    vec4 c = texelFetch(u_position, px, 0);
    float centre = texelFetch(u_input, px, 0).r;
    if (c.w == 0.0) { out_ao = centre; return; }
    float sum = 0.0;
    float wsum = 0.0;
    for (int i = -u_blur_radius; i <= u_blur_radius; ++i) {
        ivec2 q = clamp(px + i * u_direction, ivec2(0), size - 1);
        vec4 p = texelFetch(u_position, q, 0);
        float dz = (p.z - c.z) / u_depth_scale;
        float w = p.w * exp(-0.5 * float(i * i) / (u_blur_sigma * u_blur_sigma))
                  * exp(-0.6931471805599453 * dz * dz);
        sum += w * texelFetch(u_input, q, 0).r;
        wsum += w;
    }
    out_ao = sum / wsum;
}
