"""Test helpers: an encoder that inverts the contract's decoding, constant ONNX models, and
a box mesh with its silhouette.

The encoder is written from the formulas in ``contract``'s docstring, independently of
``runtime.decode`` (it is the oracle the decoder is tested against).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from bislim6d.runtime.contract import ModelSpec
from bislim6d.runtime.keypoints import box_keypoints, project
from bislim6d.runtime.letterbox import Letterbox
from bislim6d.runtime.ply import Mesh

BACKGROUND_CONF_LOGIT = -12.0
OBJECT_CONF_LOGIT = 6.0


def level_offsets(spec: ModelSpec) -> list[int]:
    """Row index where each stride's predictors start in ``raw``."""
    H, W = spec.input_size
    offsets, start = [], 0
    for s in spec.strides:
        offsets.append(start)
        start += (H // s) * (W // s) * spec.num_anchors
    return offsets


def predictor_row(spec: ModelSpec, level: int, row: int, col: int, anchor: int = 0) -> int:
    """Row of ``raw`` for (stride level, grid row, grid column, anchor)."""
    cols = spec.input_size[1] // spec.strides[level]
    return level_offsets(spec)[level] + (row * cols + col) * spec.num_anchors + anchor


def encode_at(
    spec, raw, level, row, col, keypoints, class_id, anchor=0, conf_logit=OBJECT_CONF_LOGIT,
    direct=None,
):  # fmt: skip
    """Write keypoints (9, 2) input px of one object into predictor (level, row, col, anchor),
    and its direct channels (D,) when given."""
    stride = spec.strides[level]
    aw, ah = (
        (1.0, 1.0) if spec.anchors is None else np.asarray(spec.anchors[level][anchor]) / stride
    )
    r = predictor_row(spec, level, row, col, anchor)
    gx, gy = keypoints[:, 0] / stride - col, keypoints[:, 1] / stride - row
    # centroid: x = (2 sigmoid(r0) - 0.5 + cx) s  =>  r0 = logit((x/s - cx + 0.5) / 2)
    px, py = (gx[0] + 0.5) / 2.0, (gy[0] + 0.5) / 2.0
    assert 0.0 < px < 1.0 and 0.0 < py < 1.0, "centroid outside the reach of this cell"
    raw[r, 0], raw[r, 1] = np.log(px / (1 - px)), np.log(py / (1 - py))
    raw[r, 2:18:2], raw[r, 3:18:2] = gx[1:] / aw, gy[1:] / ah  # corners: x = (r aw + cx) s
    raw[r, 18] = conf_logit
    raw[r, 19 : 19 + spec.num_classes] = -10.0
    raw[r, 19 + class_id] = 10.0
    if direct is not None:
        raw[r, 19 + spec.num_classes :] = direct
    return r


def encode_objects(spec: ModelSpec, objects, neighbours: bool = False) -> np.ndarray:
    """Raw output (N, 19 + C) float32 holding objects [(class_id, keypoints (9, 2) input px)].

    Each object goes to the cell of its centroid at the first stride whose cell is free
    (so objects close together still fit); with ``neighbours`` the 4-connected cells get
    the same keypoints at lower confidence (exercising the weighted fusion).
    """
    raw = np.zeros((spec.num_predictors, spec.num_channels), np.float64)
    raw[:, 18] = BACKGROUND_CONF_LOGIT
    used = set()
    for class_id, keypoints in objects:
        for level, stride in enumerate(spec.strides):
            col, row = (int(v) for v in np.floor(keypoints[0] / stride))
            rows, cols = spec.input_size[0] // stride, spec.input_size[1] // stride
            if (level, row, col) not in used and 0 <= row < rows and 0 <= col < cols:
                break
        else:
            raise AssertionError("no free cell for an object")
        used.add((level, row, col))
        encode_at(spec, raw, level, row, col, keypoints, class_id)
        if neighbours:
            for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                cell = (level, row + dr, col + dc)
                offset = keypoints[0] / stride - [col + dc, row + dr]  # reach: (-0.5, 1.5)
                reachable = np.all((offset > -0.45) & (offset < 1.45))
                inside = 0 <= row + dr < rows and 0 <= col + dc < cols
                if cell not in used and inside and reachable:
                    used.add(cell)
                    encode_at(spec, raw, *cell, keypoints, class_id, conf_logit=2.0)
    return raw.astype(np.float32)


def constant_model(path: Path, spec: ModelSpec, raw: np.ndarray, opset: int = 17) -> Path:
    """An ONNX model whose output ``raw`` is the constant ``raw`` (1, N, 19 + C).

    The graph consumes ``images`` (1, 3, H, W) trivially (mean x 0 added) so it is valid.
    """
    H, W = spec.input_size
    value = numpy_helper.from_array(raw.astype(np.float32)[None], "table")
    nodes = [
        helper.make_node("Constant", [], ["table"], value=value),
        helper.make_node("ReduceMean", ["images"], ["mean"], keepdims=0),
        helper.make_node("Constant", [], ["zero"], value=numpy_helper.from_array(np.float32(0))),
        helper.make_node("Mul", ["mean", "zero"], ["nothing"]),
        helper.make_node("Add", ["table", "nothing"], ["raw"]),
    ]
    graph = helper.make_graph(
        nodes, "constant",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, H, W])],
        [helper.make_tensor_value_info("raw", TensorProto.FLOAT, [1, *raw.shape])],
    )  # fmt: skip
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)])
    model.ir_version = 8
    helper.set_model_props(model, spec.to_metadata())
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def encoded_model(path, spec, K, image_size, objects, neighbours=True):
    """A constant model emitting objects [(class_id, R, t)] seen by camera K in an (h, w) image."""
    letterbox = Letterbox.fit(image_size, spec.input_size)
    encoded = [
        (c, letterbox.to_input(project(spec.keypoints_3d[c], R, t, K))) for c, R, t in objects
    ]
    return constant_model(path, spec, encode_objects(spec, encoded, neighbours))


def make_spec(num_classes: int = 3, input_size=(416, 416), anchors=None, camera=None) -> ModelSpec:
    """A small model description with boxes of a few sizes."""
    sizes = np.array([[80.0, 100.0, 90.0], [150.0, 60.0, 120.0], [60.0, 60.0, 200.0]])
    sizes = np.resize(sizes, (num_classes, 3))
    return ModelSpec(
        class_names=[f"thing{i}" for i in range(num_classes)],
        obj_ids=[10 + i for i in range(num_classes)],
        keypoints_3d=np.stack([box_keypoints(-s / 2, s) for s in sizes]),
        diameters=np.linalg.norm(sizes, axis=1),
        symmetric=[False] * num_classes,
        input_size=tuple(input_size),
        strides=[8, 16, 32],
        anchors=anchors,
        camera_matrix=camera,
    )


def rotation(rng: np.random.Generator, max_angle_deg: float = 180.0) -> np.ndarray:
    """A random rotation (3, 3) of at most ``max_angle_deg``."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = np.radians(rng.uniform(0, max_angle_deg))
    return cv2.Rodrigues(axis * angle)[0]


def rotation_error_deg(R1: np.ndarray, R2: np.ndarray) -> float:
    cos = np.clip((np.trace(R1.T @ R2) - 1) / 2, -1, 1)
    return float(np.degrees(np.arccos(cos)))


def square_keypoints(low: float, size: float) -> np.ndarray:
    """(9, 2) input px: a square's centre, then its corners as the box corners project
    (corner i at x = low + size * (i >> 2 & 1), y = low + size * (i >> 1 & 1))."""
    corners = [[low + size * (i >> 2 & 1), low + size * (i >> 1 & 1)] for i in range(8)]
    return np.array([[low + size / 2, low + size / 2], *corners])


def box_mesh(size_mm, cells: int = 8) -> Mesh:
    """A closed box of edge lengths (3,) mm, centred, each face a grid of ``cells`` x
    ``cells`` squares (two outward triangles each), so that its vertices are dense like a
    scanned mesh's."""
    steps = np.linspace(-0.5, 0.5, cells + 1)
    u, v = (a.ravel() for a in np.meshgrid(steps, steps, indexing="ij"))
    n = cells + 1
    quads = [(i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1)
             for i in range(cells) for j in range(cells)]  # fmt: skip
    vertices, faces = [], []
    for axis in range(3):
        for side in (-0.5, 0.5):
            face = np.insert(np.column_stack([u, v]), axis, side, axis=1)
            # (u, v) runs counter-clockwise seen from outside on the + side of axes 0 and 2
            # and on the - side of axis 1: flip the others
            flip = (side < 0) != (axis == 1)
            base = len(vertices) * n * n
            for a, b, c, d in quads:
                tris = ((a, b, c), (a, c, d))
                faces += [(base + x, base + z, base + y) if flip else (base + x, base + y,
                          base + z) for x, y, z in tris]  # fmt: skip
            vertices.append(face)
    return Mesh(np.vstack(vertices) * np.asarray(size_mm, float), np.array(faces, np.int64))


def coverage(
    mesh: Mesh, R: np.ndarray, t: np.ndarray, K: np.ndarray, shape, supersampling: int = 8
) -> np.ndarray:
    """(H, W) float32 in [0, 1]: the share of each pixel that ``mesh`` at pose (R (3, 3),
    t (3,) mm) covers in camera K (drawn ``supersampling`` times finer, then averaged:
    OpenCV's fill grows a polygon by up to a pixel, a bias that becomes 1/8 px here)."""
    s = supersampling
    uvw = (mesh.vertices @ R.T + t) @ K.T
    fine = (uvw[:, :2] / uvw[:, 2:]) * s + (s - 1) / 2  # pixel centre i -> fine s i + 3.5
    pixels = np.round(fine * 16).astype(np.int32)
    mask = np.zeros((shape[0] * s, shape[1] * s), np.float32)
    for triangle in pixels[mesh.faces]:  # one by one: fillPoly would XOR overlapping faces
        cv2.fillConvexPoly(mask, triangle, 1.0, shift=4)
    return cv2.resize(mask, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)


def silhouette(mesh: Mesh, R: np.ndarray, t: np.ndarray, K: np.ndarray, shape) -> np.ndarray:
    """(H, W) bool: the pixels that ``mesh`` at pose (R, t) covers at least half of."""
    return coverage(mesh, R, t, K, shape) >= 0.5


def box_scene(rng: np.random.Generator, mesh: Mesh, R, t, K, shape) -> np.ndarray:
    """(H, W, 3) BGR uint8: ``mesh`` at pose (R, t) drawn reddish and noisy on a noisy
    green background, anti-aliased at its outline."""
    background = rng.normal((60, 140, 60), 20, (*shape, 3))
    box = rng.normal((50, 60, 190), 20, (*shape, 3))
    alpha = coverage(mesh, R, t, K, shape)[..., None]
    return np.clip(alpha * box + (1 - alpha) * background, 0, 255).astype(np.uint8)
