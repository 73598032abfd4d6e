// The seed's "Vertex Shader (Gouraud interpolation)", ported to the core profile.
// Fixed typos: gl_modelView_Matrix -> V*M, gl_lightSource/fl_LightSource -> uniforms,
// `vec3 l = normalize(position - v)` mixed vec4/vec3 -> explicit .xyz, `float p = 16` -> 16.0,
// max(0, ...) -> max(0.0, ...). Like the seed: eye space, Blinn half vector, no n·l guard.
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
uniform vec3 seed_light_position;  // world space (gl_LightSource[0].position)
uniform vec4 seed_cr;              // gl_FrontMaterial.diffuse
uniform vec4 seed_cl;              // gl_LightSource[0].diffuse
out vec4 frag_color;

void main() {
    vec4 v = V * M * vec4(position, 1.0);
    vec3 n = normalize(mat3(V * M) * normal);
    vec3 l = normalize((V * vec4(seed_light_position, 1.0)).xyz - v.xyz);
    vec3 h = normalize(l - normalize(v.xyz));

    float p = 16.0;
    vec4 cr = seed_cr;
    vec4 cl = seed_cl;
    vec4 ca = vec4(0.2, 0.2, 0.2, 1.0);

    vec4 color;
    if (dot(h, n) > 0.0)
        color = cr * (ca + cl * max(0.0, dot(n, l))) + cl * pow(dot(h, n), p);
    else
        color = cr * (ca + cl * max(0.0, dot(n, l)));

    frag_color = color;
    gl_Position = P * v;
}
