// Alchemy AO (McGuire et al. 2011), shared verbatim by the compute and the
// fragment variants so that masked and full AO give the same bits:
//   A = max(0, 1 - (2 sigma / s) sum_i max(0, v_i . n + z_C beta) / (v_i . v_i + eps))^k
// sigma = u_intensity * u_radius keeps the result independent of scene scale;
// samples farther than the world-space radius do not count.
uniform sampler2D u_position;
uniform sampler2D u_normal;
uniform float u_radius;
uniform float u_proj_scale;   // pixels per view-space unit at distance 1
uniform int u_samples;
uniform float u_intensity;
uniform float u_beta;
uniform float u_k;
uniform float u_turns;
uniform ivec2 u_size;

const float TAU = 6.28318530717958647692;

float ao_noise(ivec2 px) {  // interleaved gradient noise: a fixed per-pixel rotation
    return fract(52.9829189 * fract(dot(vec2(px), vec2(0.06711056, 0.00583715))));
}

float alchemy_ao(ivec2 px) {
    vec4 c = texelFetch(u_position, px, 0);
    if (c.w == 0.0) return 1.0;
    vec3 C = c.xyz;
    vec3 n = texelFetch(u_normal, px, 0).xyz;
    float r2 = u_radius * u_radius;
    float eps = 1e-4 * r2;
    float screen_radius = u_radius * u_proj_scale / max(-C.z, 1e-30);
    float phi = ao_noise(px) * TAU;
    float sum = 0.0;
    for (int i = 0; i < u_samples; ++i) {
        float alpha = (float(i) + 0.5) / float(u_samples);
        float h = screen_radius * alpha;
        float theta = alpha * u_turns * TAU + phi;
        ivec2 q = px + ivec2(round(h * vec2(cos(theta), sin(theta))));
        q = clamp(q, ivec2(0), u_size - 1);
        vec4 p = texelFetch(u_position, q, 0);
        vec3 v = p.xyz - C;
        float vv = dot(v, v);
        float w = (p.w != 0.0 && vv <= r2) ? 1.0 : 0.0;
        sum += w * max(0.0, dot(v, n) + C.z * u_beta) / (vv + eps);
    }
    float a = max(0.0, 1.0 - (2.0 * u_intensity * u_radius / float(u_samples)) * sum);
    return pow(a, u_k);
}
