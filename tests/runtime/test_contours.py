"""Contour models: their points outline the mesh's silhouette, their normals point out of
it, and the sidecar is read back as written or refused with a message naming the file."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bislim6d.runtime.contours import (
    build_contour_model,
    contour_sidecar_path,
    load_contour_models,
    save_contour_models,
    view_rotation,
)
from bislim6d.runtime.errors import ModelFormatError

from .helpers import box_mesh, silhouette

SIZE = (80.0, 100.0, 60.0)
DIAMETER = float(np.linalg.norm(SIZE))
K = np.array([[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
SHAPE = (480, 640)


@pytest.fixture(scope="module")
def box_model():
    return build_contour_model(box_mesh(SIZE), DIAMETER, views=60, points=64)


def _seen_from_view(model, view: int, distance: float = 3000.0):
    """(R, t) of a camera looking at the object from exactly one of the model's views."""
    return view_rotation(model.views[view]), np.array([0.0, 0.0, distance])


@pytest.mark.parametrize("view", [0, 17, 41])
def test_points_lie_on_the_silhouette_outline(box_model, view):
    R, t = _seen_from_view(box_model, view)
    assert box_model.nearest_view(R, t) == view
    mask = silhouette(box_mesh(SIZE), R, t, K, SHAPE).astype(np.uint8)
    outline = mask - cv2.erode(mask, np.ones((3, 3), np.uint8))
    distance = cv2.distanceTransform(1 - outline, cv2.DIST_L2, 5)
    uvw = (box_model.points[view] @ R.T + t) @ K.T
    uv = np.round(uvw[:, :2] / uvw[:, 2:]).astype(int)
    assert np.median(distance[uv[:, 1], uv[:, 0]]) <= 1.0
    assert distance[uv[:, 1], uv[:, 0]].max() <= 2.0


def test_normals_point_out_of_the_silhouette(box_model):
    R, t = _seen_from_view(box_model, 5, distance=800.0)
    mask = silhouette(box_mesh(SIZE), R, t, K, SHAPE)
    points = box_model.points[5] @ R.T + t
    normals = box_model.normals[5] @ R.T

    def pixels(camera_points):
        uvw = camera_points @ K.T
        return np.round(uvw[:, :2] / uvw[:, 2:]).astype(int)

    outside = pixels(points + 6 * normals)
    inside = pixels(points - 6 * normals)
    assert not mask[outside[:, 1], outside[:, 0]].any()
    assert mask[inside[:, 1], inside[:, 0]].mean() >= 0.9  # corners may cut across


def test_the_sidecar_reads_back_what_was_written(box_model, tmp_path):
    path = contour_sidecar_path(tmp_path / "model.onnx")
    assert path.name == "model.contours.npz"
    save_contour_models(path, {7: box_model}, {7: DIAMETER})
    loaded = load_contour_models(path, [7], [DIAMETER])[7]
    np.testing.assert_allclose(loaded.points, box_model.points, atol=0.05)  # float16 mm
    np.testing.assert_allclose(loaded.normals, box_model.normals, atol=1e-3)
    np.testing.assert_array_equal(loaded.views, box_model.views)


@pytest.mark.parametrize(
    ("obj_ids", "diameters", "message"),
    [
        ([7, 8], [DIAMETER, DIAMETER], "no contours of object 8"),
        ([7], [2 * DIAMETER], "contours of another mesh"),
    ],
)
def test_a_sidecar_of_other_objects_is_refused(box_model, tmp_path, obj_ids, diameters, message):
    path = tmp_path / "m.contours.npz"
    save_contour_models(path, {7: box_model}, {7: DIAMETER})
    with pytest.raises(ModelFormatError, match=message):
        load_contour_models(path, obj_ids, diameters)


def test_missing_unreadable_and_other_version_sidecars_are_refused(tmp_path):
    path = tmp_path / "m.contours.npz"
    with pytest.raises(ModelFormatError, match="bislim6d contours"):
        load_contour_models(path, [7], [DIAMETER])
    path.write_bytes(b"not a zip")
    with pytest.raises(ModelFormatError, match="not a readable contour file"):
        load_contour_models(path, [7], [DIAMETER])
    np.savez(path, version=np.array(99))
    with pytest.raises(ModelFormatError, match="version 99"):
        load_contour_models(path, [7], [DIAMETER])


def test_a_mesh_without_faces_is_refused():
    mesh = box_mesh(SIZE)
    mesh.faces = mesh.faces[:0]
    with pytest.raises(ValueError, match="no faces"):
        build_contour_model(mesh, DIAMETER, views=20, points=16)
