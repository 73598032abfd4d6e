// The Phong reflection model, as in docs/conventions.md. Included after the #version line.
// Defines: BLINN (n·h instead of v·r), VIEWER_AT_INFINITY (v = view_to_viewer, not towards cam_pos),
// GUARD (spec = 0 where n·l <= 0), ATTENUATION (a point light with light_attenuation[i].w >= 1 scales
// diffuse and specular by 1/(kc + kl·d + kq·d²), (kc, kl, kq) = .xyz, and with .w = 2 its ambient too),
// ENERGY (spec · (α + 2)/(2π), Blinn (α + 8)/(8π)), BRDF (spec · (α + 2)/8), SPECULAR_NL
// (spec · max(0, n·l)), FRESNEL (Rs replaced by Schlick's Rs + (1 − Rs)(1 − v·h)^5). The mode
// shaders read TWO_SIDED (a back face, !gl_FrontFacing, lit with −n), gouraud VERTEX_CLAMP (each
// vertex colour clamped to [0, 1]) and, flat, FLAT_AT_FRAGMENT.
#define MAX_LIGHTS 8
#define PI 3.14159265358979
uniform vec3 cam_pos;                // set by pyrender
uniform vec3 view_to_viewer;         // VIEWER_AT_INFINITY: unit vector towards the viewer
uniform int n_lights;
uniform vec4 light_vec[MAX_LIGHTS];  // w = 1: point light position; w = 0: unit vector towards the light
uniform vec3 light_ambient[MAX_LIGHTS];
uniform vec3 light_diffuse[MAX_LIGHTS];
uniform vec3 light_specular[MAX_LIGHTS];
#ifdef ATTENUATION
uniform vec4 light_attenuation[MAX_LIGHTS];  // (kc, kl, kq, w): w = 0 none, 1 diffuse and specular, 2 ambient too
#endif
uniform vec3 mat_ambient;
uniform vec3 mat_diffuse;
uniform vec3 mat_specular;
uniform float mat_shininess;

vec3 safe_normalize(vec3 v) {
    float d = dot(v, v);
    return d > 0.0 ? v / sqrt(d) : vec3(0.0);
}

vec3 phong_model(vec3 p, vec3 n) {
#ifdef VIEWER_AT_INFINITY
    vec3 v = view_to_viewer;
#else
    vec3 v = safe_normalize(cam_pos - p);
#endif
    vec3 c = vec3(0.0);
    for (int i = 0; i < n_lights; ++i) {
        vec3 l = light_vec[i].w > 0.5 ? safe_normalize(light_vec[i].xyz - p) : light_vec[i].xyz;
        float att = 1.0;
#ifdef ATTENUATION
        vec4 k = light_attenuation[i];
        if (k.w > 0.5) {
            vec3 d = light_vec[i].xyz - p;
            float d2 = dot(d, d);
            float denom = k.x + k.y * sqrt(d2) + k.z * d2;
            att = denom > 0.0 ? 1.0 / denom : 0.0;
        }
        c += mat_ambient * light_ambient[i] * (k.w > 1.5 ? att : 1.0);
#else
        c += mat_ambient * light_ambient[i];
#endif
        float ndl = dot(n, l);
        c += mat_diffuse * light_diffuse[i] * max(ndl, 0.0) * att;
#ifdef BLINN
        float x = dot(n, safe_normalize(l + v));
#else
        float x = dot(v, 2.0 * ndl * n - l);
#endif
        float s = mat_shininess == 0.0 ? 1.0 : (x > 0.0 ? exp2(mat_shininess * log2(x)) : 0.0);
#ifdef GUARD
        if (ndl <= 0.0) s = 0.0;
#endif
#ifdef ENERGY
#ifdef BLINN
        s *= (mat_shininess + 8.0) / (8.0 * PI);
#else
        s *= (mat_shininess + 2.0) / (2.0 * PI);
#endif
#endif
#ifdef BRDF
        s *= (mat_shininess + 2.0) / 8.0;
#endif
#ifdef SPECULAR_NL
        s *= max(ndl, 0.0);
#endif
#ifdef FRESNEL
        float m = 1.0 - clamp(dot(v, safe_normalize(l + v)), 0.0, 1.0);
        float w = m * m * m * m * m;
        vec3 rs = mat_specular + (vec3(1.0) - mat_specular) * w;
#else
        vec3 rs = mat_specular;
#endif
        c += rs * light_specular[i] * s * att;
    }
    return c;
}
