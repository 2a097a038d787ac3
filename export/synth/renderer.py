"""Offscreen rasteriser: moderngl on a standalone EGL context (Mesa llvmpipe on a CPU).

One pass draws a whole scene with a z-buffer into an RGBA8 target: RGB is the shaded
colour, A the instance label (0 background, 1..254 object instances, 255 distractors,
tables and walls), so one read-back gives the image and the visible masks. The same
pass ORs bit (label - 1) into a 32-bit coverage image for every fragment of labels
1..32, before the depth test, which gives each instance's full (unoccluded) silhouette
inside the image for free. A second, colour-free pass draws one instance alone into a
window of the image plane (which may reach outside the image) for instances that are
cut by the image border.

Scenes lit by ``Lighting`` are shaded by the flat program (vertex colours, one light).
Scenes lit by ``RoomLighting`` first draw a variance shadow map from the main light,
then are shaded by the room programs (textures, several lights, soft shadows; per
vertex for dense meshes, per pixel for the rest). Labels and coverage do not depend on
the lighting.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from bislim6d.runtime.errors import Bislim6dError
from bislim6d.runtime.ply import Mesh

from . import shaders
from .geometry import gl_projection, look_at_rotation, shifted_intrinsics

DISTRACTOR_LABEL = 255
COVERAGE_LABELS = 32  # labels 1..32 get a bit in the coverage image
NEAR_MM, FAR_MM = 10.0, 20000.0
SHADOW_MAP_SIZE = 1024
DENSE_FACES = 2000  # untextured meshes with more faces are lit per vertex in room light
TEXTURE_UNIT, SHADOW_UNIT = 1, 2


class RendererError(Bislim6dError):
    """No OpenGL context could be created (no EGL, no Mesa)."""


@dataclass
class Material:
    """Surface of one draw under ``RoomLighting``.

    Attributes:
        layer: texture array layer, or -1 for vertex colours only.
        tex_transform: (2, 3) texture coordinate (mm, homogeneous) -> texture space, in
            which one period of the mirrored repeat is 2 units.
        specular: Phong specular strength.
        shininess: Phong exponent.
    """

    layer: int = -1
    tex_transform: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    specular: float = 0.1
    shininess: float = 20.0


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
        material: texture and gloss under ``RoomLighting`` (ignored by ``Lighting``).
        casts_shadow: whether it is drawn into the shadow map (not tables and walls).
    """

    key: str
    R: np.ndarray
    t: np.ndarray
    label: int
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    tint: np.ndarray = field(default_factory=lambda: np.ones(3))
    material: Material = field(default_factory=lambda: Material())
    casts_shadow: bool = True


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


@dataclass
class RoomLighting:
    """Directional lights over a table and hemispheric ambient, all in the camera frame.

    Attributes:
        directions: (L, 3) unit vectors towards each light (1 <= L <= MAX_LIGHTS); the
            first light casts shadows.
        colors: (L, 3) RGB intensities.
        ambient_up, ambient_down: (3,) RGB ambient on surfaces facing along / against up.
        up: (3,) unit table normal.
        penumbra_mm: radius of the soft shadow edge on the receiving surface.
    """

    directions: np.ndarray
    colors: np.ndarray
    ambient_up: np.ndarray
    ambient_down: np.ndarray
    up: np.ndarray
    penumbra_mm: float = 5.0


def _f4(array: np.ndarray) -> bytes:
    return np.ascontiguousarray(array, dtype="f4").tobytes()


def cache_order(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Faces in Morton order of their centroids and vertices renumbered by first use, so
    neighbouring triangles share recently shaded vertices (measured ~30% faster on
    llvmpipe for the LM-O meshes; the rendered pixels are identical).

    Returns:
        order: (V,) old index of each new vertex.
        faces: (F, 3) the reordered faces in new vertex indices.
    """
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
    return order, renumber[faces]


def cluster_vertices(
    vertices: np.ndarray, faces: np.ndarray, cell_mm: float
) -> tuple[np.ndarray, np.ndarray]:
    """A coarser copy of a mesh by vertex clustering: the vertices in each cube of side
    ``cell_mm`` merge into their mean, and the triangles that collapse are dropped.

    The copy stays within about one cell of the original surface: it is the shadow
    casters' mesh (a shadow edge moves by at most a cell; penumbrae are wider).

    Returns:
        vertices (M, 3) mm and faces (G, 3).
    """
    cells = np.floor((vertices - vertices.min(axis=0)) / cell_mm).astype(np.int64)
    _, cluster, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    cluster = cluster.reshape(-1)
    merged = np.zeros((len(counts), 3))
    np.add.at(merged, cluster, vertices)
    merged /= counts[:, None]
    tri = cluster[faces]
    keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    return merged, tri[keep]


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
        self.flat = self.ctx.program(
            vertex_shader=shaders.FLAT_VERTEX, fragment_shader=shaders.FLAT_FRAGMENT
        )
        self.room_pixel = self.ctx.program(
            vertex_shader=shaders.ROOM_PIXEL_VERTEX, fragment_shader=shaders.ROOM_PIXEL_FRAGMENT
        )
        self.room_vertex = self.ctx.program(
            vertex_shader=shaders.ROOM_VERTEX_VERTEX, fragment_shader=shaders.ROOM_VERTEX_FRAGMENT
        )
        self.silhouette = self.ctx.program(
            vertex_shader=shaders.SILHOUETTE_VERTEX, fragment_shader=shaders.SILHOUETTE_FRAGMENT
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
        self.moments = self.ctx.program(
            vertex_shader=shaders.SILHOUETTE_VERTEX, fragment_shader=shaders.MOMENTS_FRAGMENT
        )
        shadow_size = (SHADOW_MAP_SIZE, SHADOW_MAP_SIZE)
        self.shadow_map = self.ctx.texture(shadow_size, 2, dtype="f4")
        self.shadow_map.repeat_x = self.shadow_map.repeat_y = False
        self.shadow_fbo = self.ctx.framebuffer(
            color_attachments=[self.shadow_map],
            depth_attachment=self.ctx.depth_renderbuffer(shadow_size),
        )
        self._shadow_extent_mm = 1.0  # side of the square the shadow map covers
        self.textures = None
        self._vaos: dict[str, tuple] = {}
        self._radii: dict[str, float] = {}

    @_in_own_context
    def add_mesh(
        self, key: str, mesh: Mesh, cull: bool | None = None, tex: np.ndarray | None = None
    ) -> None:
        """Upload a mesh (vertices mm, faces, colours uint8, normals) under a name.

        ``cull`` skips back faces; by default it is on for closed meshes wound outward,
        whose back faces can never be seen, and off for all others. ``tex`` (N, 6) are
        the vertices' texture axes (``primitives`` module docstring). Under room light,
        meshes without ``tex`` and with more than DENSE_FACES faces are lit per vertex.
        """
        if cull is None:
            cull = is_closed_and_outward(mesh)
        order, faces = cache_order(mesh)
        pos = self.ctx.buffer(_f4(mesh.vertices[order]))
        normals = self.ctx.buffer(_f4(mesh.normals[order]))
        colors = self.ctx.buffer(np.ascontiguousarray(mesh.colors[order], dtype="u1").tobytes())
        index = self.ctx.buffer(np.ascontiguousarray(faces, dtype="i4").tobytes())
        common = [(pos, "3f", "in_pos"), (normals, "3f", "in_normal"), (colors, "3f1", "in_color")]
        flat = self.ctx.vertex_array(self.flat, common, index, index_element_size=4)
        if tex is None and len(faces) > DENSE_FACES:
            room = self.ctx.vertex_array(self.room_vertex, common, index, index_element_size=4)
        else:
            tex = np.zeros((len(mesh.vertices), 6)) if tex is None else tex
            tex_axes = self.ctx.buffer(_f4(tex[order]))
            room = self.ctx.vertex_array(
                self.room_pixel,
                [*common, (tex_axes, "3f 3f", "in_tex_u", "in_tex_v")],
                index,
                index_element_size=4,
            )
        silhouette = self.ctx.vertex_array(
            self.silhouette, [(pos, "3f", "in_pos")], index, index_element_size=4
        )
        moments = self.ctx.vertex_array(self.moments, *self._caster_buffers(mesh))
        self._vaos[key] = (flat, room, silhouette, moments, cull)
        self._radii[key] = float(np.linalg.norm(mesh.vertices, axis=1).max())

    def _caster_buffers(self, mesh: Mesh) -> tuple[list, object]:
        """Vertex and index buffers of the mesh drawn into the shadow map: dense meshes
        clustered to cells of 1/40 of their size (at least 3 mm)."""
        vertices, faces = mesh.vertices, mesh.faces
        if len(faces) > DENSE_FACES:
            size = float(np.ptp(vertices, axis=0).max())
            vertices, faces = cluster_vertices(vertices, faces, max(3.0, size / 40))
        pos = self.ctx.buffer(_f4(vertices))
        index = self.ctx.buffer(np.ascontiguousarray(faces, dtype="i4").tobytes())
        return [(pos, "3f", "in_pos")], index

    @_in_own_context
    def set_textures(self, layers: np.ndarray) -> None:
        """Upload the texture layers (L, S, S, 3) uint8 RGB that materials refer to."""
        count, size = layers.shape[0], layers.shape[1]
        if self.textures is not None:
            self.textures.release()
        self.textures = self.ctx.texture_array(
            (size, size, count), 3, np.ascontiguousarray(layers, np.uint8).tobytes()
        )
        self.textures.build_mipmaps()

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

    @staticmethod
    def _set_instance(program, item: DrawItem) -> None:
        program["tint"].write(_f4(item.tint))
        program["label"].value = float(item.label)
        has_bit = 1 <= item.label <= COVERAGE_LABELS
        program["coverage_bit"].value = 1 << (item.label - 1) if has_bit else 0

    @_in_own_context
    def render(
        self, K: np.ndarray, items: list[DrawItem], light: Lighting | RoomLighting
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

        room = isinstance(light, RoomLighting)
        if room:
            shadow_P = self._draw_shadow_map(items, light)
        m = self.margin
        canvas_w, canvas_h = self.width + 2 * m, self.height + 2 * m
        self.fbo.use()
        self.ctx.viewport = (0, 0, canvas_w, canvas_h)
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.coverage.write(self._zeros)
        self.coverage.bind_to_image(0, read=True, write=True)
        self.ctx.enable(moderngl.DEPTH_TEST)
        P = gl_projection(shifted_intrinsics(K, -m, -m), canvas_w, canvas_h, NEAR_MM, FAR_MM)
        if room:
            self._set_room_lighting(light, shadow_P, P)
        else:
            self._set_flat_lighting(light, P)
        for item in items:
            flat, room_vao, _, _, cull = self._vaos[item.key]
            vao = room_vao if room else flat
            self._set_pose(vao.program, item)
            self._set_instance(vao.program, item)
            self._set_culling(cull)
            if room:
                self._set_material(vao.program, item.material)
                # Only objects need the margin (for their coverage bits).
                self.ctx.scissor = None if item.label <= COVERAGE_LABELS else (m, m, *self.size)
            vao.render()
        self.ctx.scissor = None
        raw = self.fbo.read(viewport=(m, m, self.width, self.height), components=4, alignment=1)
        image = np.frombuffer(raw, np.uint8).reshape(self.height, self.width, 4)
        self.ctx.memory_barrier()
        coverage = np.frombuffer(self.coverage.read(), np.uint32).reshape(canvas_h, canvas_w)
        return image[:, :, :3], image[:, :, 3], coverage

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) px of the image."""
        return self.width, self.height

    def _set_flat_lighting(self, light: Lighting, P: np.ndarray) -> None:
        program = self.flat
        program["P"].write(_f4(P.T))
        program["light_dir"].write(_f4(light.direction / np.linalg.norm(light.direction)))
        program["light_color"].write(_f4(light.color))
        program["ambient"].write(_f4(light.ambient))
        program["specular"].value = float(light.specular)
        program["shininess"].value = float(light.shininess)

    def _set_room_lighting(self, light: RoomLighting, shadow_P: np.ndarray, P: np.ndarray) -> None:
        count = len(light.directions)
        if not 1 <= count <= shaders.MAX_LIGHTS:
            raise ValueError(f"RoomLighting needs 1..{shaders.MAX_LIGHTS} lights, got {count}")
        directions = np.zeros((shaders.MAX_LIGHTS, 3))
        colors = np.zeros((shaders.MAX_LIGHTS, 3))  # unused lights stay black
        directions[:count] = light.directions / np.linalg.norm(
            light.directions, axis=1, keepdims=True
        )
        colors[:count] = light.colors
        texel_mm = self._shadow_extent_mm / SHADOW_MAP_SIZE
        lod = float(np.log2(max(light.penumbra_mm / texel_mm, 1.0)))
        for program in (self.room_pixel, self.room_vertex):
            program["P"].write(_f4(P.T))
            program["light_dir"].write(_f4(directions))
            program["light_color"].write(_f4(colors))
            program["ambient_up"].write(_f4(light.ambient_up))
            program["ambient_down"].write(_f4(light.ambient_down))
            program["up"].write(_f4(light.up / np.linalg.norm(light.up)))
            program["shadow_P"].write(_f4(shadow_P.T))
            program["shadow_lod"].value = lod
            program["shadow_moments"].value = SHADOW_UNIT
        self.room_pixel["textures"].value = TEXTURE_UNIT
        if self.textures is not None:
            self.textures.use(location=TEXTURE_UNIT)
        self.shadow_map.use(location=SHADOW_UNIT)

    def _set_material(self, program, material: Material) -> None:
        program["specular"].value = float(material.specular)
        program["shininess"].value = float(material.shininess)
        if program is self.room_pixel:
            program["layer"].value = int(material.layer if self.textures is not None else -1)
            # mat3x2 is column-major: the columns are those of the (2, 3) matrix.
            program["tex_transform"].write(_f4(np.asarray(material.tex_transform).T))

    def _draw_shadow_map(self, items: list[DrawItem], light: RoomLighting) -> np.ndarray:
        """Depth moments (z, z^2) of the shadow casters seen from the first light,
        orthographically over the smallest sphere about their centroid that holds their
        bounding spheres, then mipmapped (the mip level of a lookup blurs the shadow).

        Returns:
            (4, 4) camera point (mm, homogeneous) -> (u, v, depth, 1) in the shadow map.
        """
        import moderngl

        casters = [item for item in items if item.casts_shadow]
        towards = light.directions[0] / np.linalg.norm(light.directions[0])
        view = look_at_rotation(-towards, np.array([0.0, -1.0, 0.0]))  # rows: light axes
        if casters:
            centres = np.array([item.t for item in casters])
            centre = centres.mean(axis=0)
            reach = np.array([self._bound_radius(item) for item in casters])
            radius = float((np.linalg.norm(centres - centre, axis=1) + reach).max())
        else:
            centre, radius = np.zeros(3), 1.0
        self._shadow_extent_mm = 2.0 * radius
        clip = np.eye(4)
        clip[:3, :3] = view / radius
        clip[:3, 3] = -view @ centre / radius
        self.shadow_fbo.use()
        self.ctx.viewport = (0, 0, SHADOW_MAP_SIZE, SHADOW_MAP_SIZE)
        self.shadow_fbo.clear(1.0, 1.0, 0.0, 0.0, depth=1.0)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.moments["P"].write(_f4(clip.T))
        self._set_culling(False)  # a clustered copy need not be closed: draw both sides
        for item in casters:
            self._set_pose(self.moments, item)
            self._vaos[item.key][3].render()
        self.shadow_map.build_mipmaps()
        to_unit = np.diag([0.5, 0.5, 0.5, 1.0])
        to_unit[:3, 3] = 0.5
        return to_unit @ clip

    def _bound_radius(self, item: DrawItem) -> float:
        """mm, radius about the item's origin of a sphere holding it (scale included)."""
        return self._radii[item.key] * float(np.max(item.scale))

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
        if w <= 0 or h <= 0:  # a window wholly off the canvas (GL would read out of bounds)
            return np.zeros((max(h, 0), max(w, 0)), bool)
        self.sil_fbo.use()
        self.ctx.viewport = (0, 0, w, h)
        self.sil_fbo.clear(0.0, viewport=(0, 0, w, h))
        self.ctx.disable(moderngl.DEPTH_TEST)
        program = self.silhouette
        program["P"].write(
            _f4(gl_projection(shifted_intrinsics(K, x0, y0), w, h, NEAR_MM, FAR_MM).T)
        )
        self._set_pose(program, item)
        _, _, silhouette, _, cull = self._vaos[item.key]
        self._set_culling(cull)
        silhouette.render()
        raw = self.sil_fbo.read(viewport=(0, 0, w, h), components=1, alignment=1)
        return np.frombuffer(raw, np.uint8).reshape(h, w) > 127

    def release(self) -> None:
        """Free the GL context."""
        self.ctx.release()
