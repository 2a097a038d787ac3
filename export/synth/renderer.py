"""Offscreen rasteriser: moderngl on a standalone EGL context (Mesa llvmpipe on a CPU).

One pass draws a whole scene with a z-buffer into an RGBA8 target: RGB is the shaded
colour, A the instance label (0 background, 1..254 object instances, 255 distractors),
so one read-back gives the image and the visible masks. The same pass ORs bit (label - 1)
into a 32-bit coverage image for every fragment of labels 1..32, before the depth test,
which gives each instance's full (unoccluded) silhouette inside the image for free. A
second, colour-free pass draws one instance alone into a window of the image plane
(which may reach outside the image) for instances that are cut by the image border.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from bislim6d.runtime.errors import Bislim6dError
from bislim6d.runtime.ply import Mesh

from .geometry import gl_projection, shifted_intrinsics

DISTRACTOR_LABEL = 255
COVERAGE_LABELS = 32  # labels 1..32 get a bit in the coverage image
NEAR_MM, FAR_MM = 10.0, 20000.0

# Pose of one draw: projection P, rotation R, translation t (mm), per-axis scale S.
_POSE = """
#version 330
uniform mat4 P;
uniform mat3 R;
uniform vec3 t;
uniform vec3 S;
in vec3 in_pos;
"""

_VERTEX = (
    _POSE
    + """
in vec3 in_normal;
in vec3 in_color;
out vec3 v_cam;
out vec3 v_normal;
out vec3 v_color;
void main() {
    v_cam = R * (S * in_pos) + t;
    v_normal = R * (in_normal / S);
    v_color = in_color;
    gl_Position = P * vec4(v_cam, 1.0);
}
"""
)

_SHADED = """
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

_SILHOUETTE_VERTEX = _POSE + "void main() { gl_Position = P * vec4(R * (S * in_pos) + t, 1.0); }"

_SILHOUETTE = """
#version 330
out float f_mask;
void main() { f_mask = 1.0; }
"""


class RendererError(Bislim6dError):
    """No OpenGL context could be created (no EGL, no Mesa)."""


@dataclass
class DrawItem:
    """One mesh instance in a scene.

    Attributes:
        key: name of a mesh added with ``Renderer.add_mesh``.
        R: (3, 3) rotation model -> camera.
        t: (3,) mm translation model -> camera.
        label: 1..254 for object instances, ``DISTRACTOR_LABEL`` for distractors.
        scale: (3,) per-axis scale applied in the model frame (primitives), else ones.
        tint: (3,) RGB factors multiplying the vertex colours.
    """

    key: str
    R: np.ndarray
    t: np.ndarray
    label: int
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    tint: np.ndarray = field(default_factory=lambda: np.ones(3))


@dataclass
class Lighting:
    """Ambient + one directional light, all in the camera frame.

    Attributes:
        direction: (3,) unit vector from the surface towards the light.
        color: (3,) RGB intensity of the directional light.
        ambient: (3,) RGB ambient intensity.
        specular: Phong specular strength.
        shininess: Phong exponent.
    """

    direction: np.ndarray
    color: np.ndarray
    ambient: np.ndarray
    specular: float = 0.2
    shininess: float = 20.0


def _f4(array: np.ndarray) -> bytes:
    return np.ascontiguousarray(array, dtype="f4").tobytes()


def cache_friendly(mesh: Mesh) -> Mesh:
    """The same mesh with faces in Morton order of their centroids and vertices renumbered
    by first use, so neighbouring triangles share recently shaded vertices (measured ~30%
    faster on llvmpipe for the LM-O meshes; the rendered pixels are identical)."""
    centroids = mesh.vertices[mesh.faces].mean(axis=1)
    lo, span = centroids.min(axis=0), np.ptp(centroids, axis=0) + 1e-9
    cells = ((centroids - lo) / span * 1023).astype(np.int64)  # 10 bits per axis
    code = np.zeros(len(cells), np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    faces = mesh.faces[np.argsort(code, kind="stable")]
    used, first = np.unique(faces.reshape(-1), return_index=True)
    order = used[np.argsort(first)]
    renumber = np.empty(len(mesh.vertices), np.int64)
    renumber[order] = np.arange(len(order))
    return Mesh(mesh.vertices[order], renumber[faces], mesh.colors[order], mesh.normals[order])


def is_closed_and_outward(mesh: Mesh) -> bool:
    """True when every directed edge occurs once and its reverse too (closed, consistently
    wound) and the enclosed signed volume is positive (counter-clockwise seen from outside).
    Vertices at the same position count as one (flat-shaded meshes repeat them)."""
    points, weld = np.unique(mesh.vertices, axis=0, return_inverse=True)
    faces = weld.reshape(-1)[mesh.faces]
    n = np.int64(len(points))
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    codes = directed[:, 0] * n + directed[:, 1]
    unique = np.unique(codes)
    if len(unique) != len(codes) or not np.isin(directed[:, 1] * n + directed[:, 0], unique).all():
        return False
    tri = points[faces]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()) > 0


def _create_context():
    import moderngl

    try:
        return moderngl.create_standalone_context(backend="egl")
    except Exception as exc:  # moderngl raises plain Exception when EGL is unusable
        raise RendererError(f"cannot create a headless OpenGL (EGL) context: {exc}") from None


def _in_own_context(method):
    """Run a Renderer method with its GL context current (several may live in a process)."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        with self.ctx:
            return method(self, *args, **kwargs)

    return wrapper


class Renderer:
    """Renders scenes of meshes at poses through intrinsics K.

    Args:
        width, height: px, the image size.
        margin: px drawn around the image in the main pass, so that the coverage bits
            hold the whole silhouette of objects reaching up to this far outside it.
        silhouette_scale: a solo silhouette window may be this many times the image size
            (objects reaching farther outside the image are measured up to that extent).
    """

    def __init__(
        self, width: int, height: int, margin: int = 128, silhouette_scale: int = 3
    ) -> None:
        self.ctx = _create_context()
        self.width, self.height, self.margin = width, height, margin
        canvas = (width + 2 * margin, height + 2 * margin)
        self.shaded = self.ctx.program(vertex_shader=_VERTEX, fragment_shader=_SHADED)
        self.silhouette = self.ctx.program(
            vertex_shader=_SILHOUETTE_VERTEX, fragment_shader=_SILHOUETTE
        )
        self.fbo = self.ctx.framebuffer(
            color_attachments=[self.ctx.renderbuffer(canvas, 4)],
            depth_attachment=self.ctx.depth_renderbuffer(canvas),
        )
        self.coverage = self.ctx.texture(canvas, 1, dtype="u4")
        self._zeros = bytes(4 * canvas[0] * canvas[1])
        self.max_window = (silhouette_scale * width, silhouette_scale * height)
        self.sil_fbo = self.ctx.framebuffer(
            color_attachments=[self.ctx.renderbuffer(self.max_window, 1)]
        )
        self._vaos: dict[str, tuple] = {}

    @_in_own_context
    def add_mesh(self, key: str, mesh: Mesh, cull: bool | None = None) -> None:
        """Upload a mesh (vertices mm, faces, colours uint8, normals) under a name.

        ``cull`` skips back faces; by default it is on for closed meshes wound outward,
        whose back faces can never be seen, and off for all others.
        """
        if cull is None:
            cull = is_closed_and_outward(mesh)
        mesh = cache_friendly(mesh)
        pos = self.ctx.buffer(_f4(mesh.vertices))
        normals = self.ctx.buffer(_f4(mesh.normals))
        colors = self.ctx.buffer(np.ascontiguousarray(mesh.colors, dtype="u1").tobytes())
        index = self.ctx.buffer(np.ascontiguousarray(mesh.faces, dtype="i4").tobytes())
        shaded = self.ctx.vertex_array(
            self.shaded,
            [(pos, "3f", "in_pos"), (normals, "3f", "in_normal"), (colors, "3f1", "in_color")],
            index,
            index_element_size=4,
        )
        silhouette = self.ctx.vertex_array(
            self.silhouette, [(pos, "3f", "in_pos")], index, index_element_size=4
        )
        self._vaos[key] = (shaded, silhouette, cull)

    def _set_culling(self, cull: bool) -> None:
        import moderngl

        # The image is not flipped (v down = GL window y up), which mirrors the winding:
        # an outward counter-clockwise face appears clockwise in window coordinates.
        self.ctx.front_face = "cw"
        if cull:
            self.ctx.enable(moderngl.CULL_FACE)
        else:
            self.ctx.disable(moderngl.CULL_FACE)

    @staticmethod
    def _set_pose(program, item: DrawItem) -> None:
        program["R"].write(_f4(np.asarray(item.R).T))  # GLSL matrices are column-major
        program["t"].write(_f4(item.t))
        program["S"].write(_f4(item.scale))

    @_in_own_context
    def render(
        self, K: np.ndarray, items: list[DrawItem], light: Lighting
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Draw a scene with depth testing.

        Returns:
            rgb: (H, W, 3) uint8 shaded colour (black where nothing was drawn).
            labels: (H, W) uint8 label of the visible surface at each pixel (0 = none).
            coverage: (H + 2 margin, W + 2 margin) uint32 over the image and its margin
                (image pixel (u, v) at [v + margin, u + margin]): bit (label - 1) set where
                instance ``label`` (1..32) covers the pixel, hidden or not.
        """
        import moderngl

        m = self.margin
        canvas_w, canvas_h = self.width + 2 * m, self.height + 2 * m
        self.fbo.use()
        self.ctx.viewport = (0, 0, canvas_w, canvas_h)
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.coverage.write(self._zeros)
        self.coverage.bind_to_image(0, read=True, write=True)
        self.ctx.enable(moderngl.DEPTH_TEST)
        program = self.shaded
        P = gl_projection(shifted_intrinsics(K, -m, -m), canvas_w, canvas_h, NEAR_MM, FAR_MM)
        program["P"].write(_f4(P.T))
        program["light_dir"].write(_f4(light.direction / np.linalg.norm(light.direction)))
        program["light_color"].write(_f4(light.color))
        program["ambient"].write(_f4(light.ambient))
        program["specular"].value = float(light.specular)
        program["shininess"].value = float(light.shininess)
        for item in items:
            self._set_pose(program, item)
            program["tint"].write(_f4(item.tint))
            program["label"].value = float(item.label)
            has_bit = 1 <= item.label <= COVERAGE_LABELS
            program["coverage_bit"].value = 1 << (item.label - 1) if has_bit else 0
            shaded, _, cull = self._vaos[item.key]
            self._set_culling(cull)
            shaded.render()
        raw = self.fbo.read(viewport=(m, m, self.width, self.height), components=4, alignment=1)
        image = np.frombuffer(raw, np.uint8).reshape(self.height, self.width, 4)
        self.ctx.memory_barrier()
        coverage = np.frombuffer(self.coverage.read(), np.uint32).reshape(canvas_h, canvas_w)
        return image[:, :, :3], image[:, :, 3], coverage

    @_in_own_context
    def render_silhouette(
        self, K: np.ndarray, item: DrawItem, window: tuple[int, int, int, int]
    ) -> np.ndarray:
        """Coverage of one instance drawn alone, in a window of the image plane.

        Args:
            K: (3, 3) intrinsics of the image.
            item: the instance.
            window: (x0, y0, w, h) px in image coordinates; may extend past the image,
                at most ``silhouette_scale`` times the image size.

        Returns:
            (h, w) bool, True where the instance covers a pixel centre.
        """
        import moderngl

        x0, y0, w, h = window
        w, h = min(w, self.max_window[0]), min(h, self.max_window[1])
        self.sil_fbo.use()
        self.ctx.viewport = (0, 0, w, h)
        self.sil_fbo.clear(0.0, viewport=(0, 0, w, h))
        self.ctx.disable(moderngl.DEPTH_TEST)
        program = self.silhouette
        program["P"].write(
            _f4(gl_projection(shifted_intrinsics(K, x0, y0), w, h, NEAR_MM, FAR_MM).T)
        )
        self._set_pose(program, item)
        _, silhouette, cull = self._vaos[item.key]
        self._set_culling(cull)
        silhouette.render()
        raw = self.sil_fbo.read(viewport=(0, 0, w, h), components=1, alignment=1)
        return np.frombuffer(raw, np.uint8).reshape(h, w) > 127

    def release(self) -> None:
        """Free the GL context."""
        self.ctx.release()
