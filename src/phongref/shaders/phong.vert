// phong: position and normal interpolated, the model per fragment.
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
INTERP out vec3 frag_position;
INTERP out vec3 frag_normal;

void main() {
    vec4 p = M * vec4(position, 1.0);
    frag_position = p.xyz;
    frag_normal = mat3(M) * normal;
    gl_Position = P * V * p;
}
