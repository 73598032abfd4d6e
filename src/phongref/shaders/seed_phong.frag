// The seed's "Pixel Shader (Phong interpolation)", ported to the core profile, typos fixed as in
// seed_gouraud.vert. Like the seed, it uses the interpolated n as it arrives (no renormalization):
// phongref's equivalent setting is phong shading with render.renormalize = false.
in vec4 v;
in vec3 n;
uniform mat4 V;
uniform vec3 seed_light_position;
uniform vec4 seed_cr;
uniform vec4 seed_cl;
out vec4 out_color;

void main() {
    vec3 nn = n;
    vec3 l = normalize((V * vec4(seed_light_position, 1.0)).xyz - v.xyz);
    vec3 h = normalize(l - normalize(v.xyz));

    float p = 16.0;
    vec4 cr = seed_cr;
    vec4 cl = seed_cl;
    vec4 ca = vec4(0.2, 0.2, 0.2, 1.0);

    vec4 color;
    if (dot(h, nn) > 0.0)
        color = cr * (ca + cl * max(0.0, dot(nn, l))) + cl * pow(dot(h, nn), p);
    else
        color = cr * (ca + cl * max(0.0, dot(nn, l)));

    out_color = vec4(color.rgb, 1.0);
}
