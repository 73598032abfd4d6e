// flat: every triangle has its own three vertices; `tangent` carries the triangle's centroid and
// `normal` its CCW face normal (or, with flat_normal = "vertex", the provoking vertex's own), so the model runs once per polygon (identical at its 3 vertices);
// TWO_SIDED: its colour for −n too. FLAT_AT_FRAGMENT: the face normal and the position go to the
// fragment shader, which runs the model per fragment.
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
layout(location = TANGENT_LOC) in vec4 tangent;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
#ifdef FLAT_AT_FRAGMENT
flat out vec3 frag_normal;
INTERP out vec3 frag_position;
#else
flat out vec3 frag_color;
#ifdef TWO_SIDED
flat out vec3 frag_color_back;
#endif
#endif

void main() {
    vec3 n = normalize(mat3(M) * normal);
#ifdef FLAT_AT_FRAGMENT
    frag_normal = n;
    frag_position = (M * vec4(position, 1.0)).xyz;
#else
    vec3 c = (M * vec4(tangent.xyz, 1.0)).xyz;
    frag_color = phong_model(c, n);
#ifdef TWO_SIDED
    frag_color_back = phong_model(c, -n);
#endif
#endif
    gl_Position = P * V * M * vec4(position, 1.0);
}
