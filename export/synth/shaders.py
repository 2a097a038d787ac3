"""GLSL sources of the renderer's programs.

Every vertex shader poses a mesh the same way: camera point = R (S x) + t (mm), with the
projection P built from K (``geometry.gl_projection``). The fragment shaders write the
shaded colour to RGB and the instance label to A; the shaded ones also OR the
instance's coverage bit into the coverage image (``renderer`` module docstring).

- ``FLAT_*``: one directional light and ambient, vertex colours (the ``float`` scenes).
- ``ROOM_*``: up to ``MAX_LIGHTS`` directional lights, the first with a soft shadow from a
  shadow map, hemispheric ambient, per-draw material; ``ROOM_PIXEL_*`` shades per pixel
  (planes, boxes: textures), ``ROOM_VERTEX_*`` per vertex (dense meshes, whose triangles
  cover about a pixel: the same image for a fraction of the work on llvmpipe, which runs
  the fragment shader on whole pixel blocks per triangle).
- ``SILHOUETTE_*``: position only; the solo silhouette pass.
- ``MOMENTS_FRAGMENT``: with ``SILHOUETTE_VERTEX``, the shadow map pass (depth moments).
"""

from __future__ import annotations

MAX_LIGHTS = 3

_POSE = """
#version 330
uniform mat4 P;
uniform mat3 R;
uniform vec3 t;
uniform vec3 S;
in vec3 in_pos;
"""


def _surface_vertex(inputs: str = "", outputs: str = "") -> str:
    """Vertex shader passing the camera point, normal and colour on, plus extra inputs
    and output statements (GLSL lines)."""
    return (
        _POSE
        + f"""
in vec3 in_normal;
in vec3 in_color;
{inputs}
out vec3 v_cam;
out vec3 v_normal;
out vec3 v_color;
void main() {{
    v_cam = R * (S * in_pos) + t;
    v_normal = R * (in_normal / S);
    v_color = in_color;
    {outputs}
    gl_Position = P * vec4(v_cam, 1.0);
}}
"""
    )


FLAT_VERTEX = _surface_vertex()

FLAT_FRAGMENT = """
#version 430
layout(r32ui, binding = 0) uniform uimage2D coverage;
uniform uint coverage_bit;
uniform vec3 tint;
uniform float label;
uniform vec3 light_dir;
uniform vec3 light_color;
uniform vec3 ambient;
uniform float specular;
uniform float shininess;
in vec3 v_cam;
in vec3 v_normal;
in vec3 v_color;
out vec4 f_color;
void main() {
    // Runs for every fragment: with an image store, the depth test comes after the shader.
    if (coverage_bit != 0u) imageAtomicOr(coverage, ivec2(gl_FragCoord.xy), coverage_bit);
    vec3 n = normalize(v_normal);
    vec3 view = normalize(-v_cam);
    if (dot(n, view) < 0.0) n = -n;  // two-sided: meshes need not be consistently wound
    float diffuse = max(dot(n, light_dir), 0.0);
    float spec = pow(max(dot(reflect(-light_dir, n), view), 0.0), shininess);
    vec3 albedo = v_color * tint;
    vec3 rgb = albedo * (ambient + diffuse * light_color) + specular * spec * light_color;
    f_color = vec4(clamp(rgb, 0.0, 1.0), label / 255.0);
}
"""

# Room lighting, shared by the per-pixel and the per-vertex programs.
_ROOM_LIGHTING = f"""
uniform vec3 light_dir[{MAX_LIGHTS}];     // towards each light, camera frame
uniform vec3 light_color[{MAX_LIGHTS}];   // zero for unused lights
uniform vec3 ambient_up;           // ambient seen by surfaces facing up (the table normal)
uniform vec3 ambient_down;
uniform vec3 up;
uniform float specular;
uniform float shininess;
uniform sampler2D shadow_moments; // mipmapped (depth, depth^2) seen from the first light
uniform mat4 shadow_P;             // camera point (mm) -> shadow map (u, v, depth) in [0, 1]
uniform float shadow_lod;          // mip level of the lookup: the width of the penumbra

// Share of the first light reaching camera point p (variance shadow map: the
// Chebyshev bound on the share of the filtered depths beyond p, light bleeding cut).
float light_reaching(vec3 p) {{
    vec4 s = shadow_P * vec4(p, 1.0);
    if (any(lessThan(s.xyz, vec3(0.0))) || any(greaterThan(s.xyz, vec3(1.0)))) return 1.0;
    vec2 m = textureLod(shadow_moments, s.xy, shadow_lod).rg;
    float d = s.z - m.x;
    float variance = max(m.y - m.x * m.x, 1e-7);
    float p_max = d <= 0.0 ? 1.0 : variance / (variance + d * d);
    return clamp((p_max - 0.25) / 0.75, 0.0, 1.0);
}}

// Colour of albedo at camera point p, n its unit normal turned towards the camera.
vec3 shade(vec3 albedo, vec3 p, vec3 n) {{
    vec3 view = normalize(-p);
    vec3 rgb = albedo * mix(ambient_down, ambient_up, 0.5 + 0.5 * dot(n, up));
    float shadow = light_reaching(p);
    // A fixed loop without branches shades fastest.
    for (int i = 0; i < {MAX_LIGHTS}; ++i) {{
        float facing = dot(n, light_dir[i]);
        float gloss = pow(max(dot(reflect(-light_dir[i], n), view), 0.0), shininess);
        gloss *= specular * step(0.0, facing);
        vec3 light = light_color[i] * (albedo * max(facing, 0.0) + gloss);
        rgb += i == 0 ? shadow * light : light;
    }}
    return rgb;
}}
"""

_COVERAGE = """
layout(r32ui, binding = 0) uniform uimage2D coverage;
uniform uint coverage_bit;
uniform float label;
"""

ROOM_PIXEL_VERTEX = _surface_vertex(
    "in vec3 in_tex_u;\nin vec3 in_tex_v;\nout vec2 v_tex;",
    "v_tex = vec2(dot(in_tex_u, S), dot(in_tex_v, S));  // texture coordinate, mm",
)

ROOM_PIXEL_FRAGMENT = (
    "#version 430\n"
    + _COVERAGE
    + _ROOM_LIGHTING
    + """
uniform vec3 tint;
uniform int layer;                 // texture layer, -1: vertex colours only
uniform mat3x2 tex_transform;      // (mm, 1) -> texture space, mirrored repeat
uniform sampler2DArray textures;
in vec3 v_cam;
in vec3 v_normal;
in vec3 v_color;
in vec2 v_tex;
out vec4 f_color;
void main() {
    if (coverage_bit != 0u) imageAtomicOr(coverage, ivec2(gl_FragCoord.xy), coverage_bit);
    vec3 n = normalize(v_normal);
    if (dot(n, v_cam) > 0.0) n = -n;
    vec3 albedo = v_color * tint;
    if (layer >= 0) {
        vec2 uv = tex_transform * vec3(v_tex, 1.0);
        vec2 mirrored = 1.0 - abs(1.0 - mod(uv, 2.0));
        // Gradients shortened by 0.7: a mip level bias of -0.5, for camera-like sharpness.
        vec2 dx = 0.7 * dFdx(uv), dy = 0.7 * dFdy(uv);
        albedo *= textureGrad(textures, vec3(mirrored, float(layer)), dx, dy).rgb;
    }
    f_color = vec4(clamp(shade(albedo, v_cam, n), 0.0, 1.0), label / 255.0);
}
"""
)

# Per-vertex (Gouraud) shading for dense meshes, whose triangles are about a pixel.
ROOM_VERTEX_VERTEX = (
    _POSE
    + _ROOM_LIGHTING
    + """
uniform vec3 tint;
in vec3 in_normal;
in vec3 in_color;
out vec3 v_rgb;
void main() {
    vec3 cam = R * (S * in_pos) + t;
    vec3 n = normalize(R * (in_normal / S));
    if (dot(n, cam) > 0.0) n = -n;
    v_rgb = shade(in_color * tint, cam, n);
    gl_Position = P * vec4(cam, 1.0);
}
"""
)

ROOM_VERTEX_FRAGMENT = (
    "#version 430\n"
    + _COVERAGE
    + """
in vec3 v_rgb;
out vec4 f_color;
void main() {
    if (coverage_bit != 0u) imageAtomicOr(coverage, ivec2(gl_FragCoord.xy), coverage_bit);
    f_color = vec4(clamp(v_rgb, 0.0, 1.0), label / 255.0);
}
"""
)

SILHOUETTE_VERTEX = _POSE + "void main() { gl_Position = P * vec4(R * (S * in_pos) + t, 1.0); }"

SILHOUETTE_FRAGMENT = """
#version 330
out float f_mask;
void main() { f_mask = 1.0; }
"""

MOMENTS_FRAGMENT = """
#version 330
out vec2 f_moments;
void main() {
    float z = gl_FragCoord.z;
    f_moments = vec2(z, z * z);
}
"""
