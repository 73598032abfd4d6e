// gouraud: the model per vertex, the colour interpolated (INTERP: smooth or noperspective);
// TWO_SIDED: the vertex colour for −n too, which a back face interpolates (fixed-function GL's two-sided lighting);
// VERTEX_CLAMP: each vertex colour clamped to [0, 1] before it is interpolated (fixed-function GL).
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
INTERP out vec3 frag_color;
#ifdef TWO_SIDED
INTERP out vec3 frag_color_back;
#endif

void main() {
    vec4 p = M * vec4(position, 1.0);
    vec3 n = safe_normalize(mat3(M) * normal);
    frag_color = phong_model(p.xyz, n);
#ifdef TWO_SIDED
    frag_color_back = phong_model(p.xyz, -n);
#endif
#ifdef VERTEX_CLAMP
    frag_color = clamp(frag_color, 0.0, 1.0);
#ifdef TWO_SIDED
    frag_color_back = clamp(frag_color_back, 0.0, 1.0);
#endif
#endif
    gl_Position = P * V * p;
}
