// gouraud: the model per vertex, the colour interpolated (INTERP: smooth or noperspective).
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
INTERP out vec3 frag_color;

void main() {
    vec4 p = M * vec4(position, 1.0);
    frag_color = phong_model(p.xyz, safe_normalize(mat3(M) * normal));
    gl_Position = P * V * p;
}
