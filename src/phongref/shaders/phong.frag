INTERP in vec3 frag_position;
INTERP in vec3 frag_normal;
out vec4 out_color;

void main() {
#ifdef NO_RENORMALIZE
    vec3 n = frag_normal;
#else
    vec3 n = safe_normalize(frag_normal);
#endif
#ifdef TWO_SIDED
    if (!gl_FrontFacing) n = -n;  // a back face lit from its other side
#endif
    out_color = vec4(phong_model(frag_position, n), 1.0);
}
