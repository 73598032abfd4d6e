#ifdef FLAT_AT_FRAGMENT
flat in vec3 frag_normal;
INTERP in vec3 frag_position;
#else
flat in vec3 frag_color;
#ifdef TWO_SIDED
flat in vec3 frag_color_back;
#endif
#endif
out vec4 out_color;

void main() {
#ifdef FLAT_AT_FRAGMENT
    vec3 n = frag_normal;
#ifdef TWO_SIDED
    if (!gl_FrontFacing) n = -n;
#endif
    out_color = vec4(phong_model(frag_position, n), 1.0);
#else
#ifdef TWO_SIDED
    out_color = vec4(gl_FrontFacing ? frag_color : frag_color_back, 1.0);
#else
    out_color = vec4(frag_color, 1.0);
#endif
#endif
}
