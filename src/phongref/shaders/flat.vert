// flat: every triangle has its own three vertices; `tangent` carries the triangle's centroid and
// `normal` its CCW face normal, so the model runs once per polygon (identical at its 3 vertices).
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
layout(location = TANGENT_LOC) in vec4 tangent;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
flat out vec3 frag_color;

void main() {
    frag_color = phong_model((M * vec4(tangent.xyz, 1.0)).xyz, normalize(mat3(M) * normal));
    gl_Position = P * V * M * vec4(position, 1.0);
}
