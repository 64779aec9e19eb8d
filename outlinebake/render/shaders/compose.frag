#version 430
// Lambert + Blinn-Phong with a headlight-like key light; AO scales the ambient
// and diffuse terms. The background is a flat grey.
uniform sampler2D u_position;
uniform sampler2D u_normal;
uniform sampler2D u_ao;
uniform int u_use_ao;
uniform vec3 u_light;        // view space, unit, towards the light
uniform vec3 u_albedo;
uniform float u_ambient;
layout(location = 0) out vec4 out_color;
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 p = texelFetch(u_position, px, 0);
    if (p.w == 0.0) { out_color = vec4(0.32, 0.34, 0.38, 1.0); return; }
    vec3 n = texelFetch(u_normal, px, 0).xyz;
    float ao = u_use_ao != 0 ? texelFetch(u_ao, px, 0).r : 1.0;
    vec3 view = normalize(-p.xyz);
    vec3 h = normalize(u_light + view);
    float diffuse = max(dot(n, u_light), 0.0);
    float spec = pow(max(dot(n, h), 0.0), 32.0) * 0.15;
    vec3 c = u_albedo * (u_ambient * ao + (1.0 - u_ambient) * diffuse * mix(1.0, ao, 0.5)) + spec;
    out_color = vec4(pow(clamp(c, 0.0, 1.0), vec3(1.0 / 2.2)), 1.0);
}
