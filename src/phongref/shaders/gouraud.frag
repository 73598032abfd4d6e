INTERP in vec3 frag_color;
#ifdef TWO_SIDED
INTERP in vec3 frag_color_back;
#endif
out vec4 out_color;

void main() {
#ifdef TWO_SIDED
    out_color = vec4(gl_FrontFacing ? frag_color : frag_color_back, 1.0);
#else
    out_color = vec4(frag_color, 1.0);
#endif
}
