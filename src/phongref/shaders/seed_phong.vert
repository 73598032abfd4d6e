// Passes the seed's `varying vec4 v; varying vec3 n;` (eye space) to its pixel shader.
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
out vec4 v;
out vec3 n;

void main() {
    v = V * M * vec4(position, 1.0);
    n = mat3(V * M) * normal;
    gl_Position = P * v;
}
