"""The rasteriser: geometry agrees with keypoints.project, z-buffer ordering, masks."""

from __future__ import annotations

import numpy as np
from synth_helpers import K_TEST, coloured_box

from bislim6d.export.synth.annotate import instance_masks
from bislim6d.export.synth.geometry import look_at_rotation, shifted_intrinsics
from bislim6d.export.synth.renderer import DISTRACTOR_LABEL, DrawItem, Lighting
from bislim6d.export.synth.scene import Placed
from bislim6d.runtime.keypoints import keypoints_from_vertices, project

LIGHT = Lighting(np.array([0.0, 0.0, -1.0]), np.full(3, 0.7), np.full(3, 0.3))
BOX = coloured_box((60.0, 40.0, 80.0)).vertices
CORNERS = {
    "box": keypoints_from_vertices(BOX)[1:],
    "plate": keypoints_from_vertices(coloured_box((200.0, 200.0, 5.0)).vertices)[1:],
}


def tilted(t: tuple[float, float, float]) -> DrawItem:
    R = look_at_rotation(np.array([0.3, 0.8, -0.5]), np.array([0.0, 0.0, 1.0]), roll=0.4)
    return DrawItem("box", R, np.array(t, float), label=1)


def placed(item: DrawItem, radius: float = 60.0, obj_id: int | None = 1) -> Placed:
    return Placed(item, item.t.copy(), radius, obj_id)


def test_mask_bbox_equals_projected_vertex_bbox(renderer) -> None:
    for t in [(0.0, 0.0, 500.0), (-55.0, 38.0, 430.0), (62.0, -41.0, 700.0)]:
        item = tilted(t)
        _, labels, coverage = renderer.render(K_TEST, [item], LIGHT)
        ys, xs = np.nonzero(labels == 1)
        uv = project(BOX, item.R, item.t, K_TEST)
        assert abs(xs.min() - uv[:, 0].min()) <= 1 and abs(xs.max() - uv[:, 0].max()) <= 1
        assert abs(ys.min() - uv[:, 1].min()) <= 1 and abs(ys.max() - uv[:, 1].max()) <= 1
        centroid = np.rint(
            project(keypoints_from_vertices(BOX)[:1], item.R, item.t, K_TEST)[0]
        ).astype(int)
        assert labels[centroid[1], centroid[0]] == 1


def test_silhouette_window_matches_full_render(renderer) -> None:
    item = tilted((20.0, -10.0, 450.0))
    _, labels, coverage = renderer.render(K_TEST, [item], LIGHT)
    window = renderer.render_silhouette(K_TEST, item, (-50, -30, 420, 300))
    assert np.array_equal(window[30 : 30 + 240, 50 : 50 + 320], labels == 1)


def test_nearer_object_wins_whatever_the_draw_order(renderer) -> None:
    near = DrawItem("box", np.eye(3), np.array([0.0, 0.0, 400.0]), label=1)
    far = DrawItem("plate", np.eye(3), np.array([10.0, 5.0, 600.0]), label=2)
    for order in ([near, far], [far, near]):
        _, labels, coverage = renderer.render(K_TEST, order, LIGHT)
        centre = project(np.zeros((1, 3)), np.eye(3), near.t, K_TEST)[0].astype(int)
        assert labels[centre[1], centre[0]] == 1
        assert (labels == 2).sum() > 0  # the plate shows around the box


def test_visib_fract_lone_and_occluded(renderer) -> None:
    target = tilted((0.0, 0.0, 600.0))
    _, labels, coverage = renderer.render(K_TEST, [target], LIGHT)
    (alone,) = instance_masks(renderer, K_TEST, [placed(target)], labels, coverage, CORNERS)
    assert alone.info["visib_fract"] == 1.0
    assert alone.info["px_count_all"] == alone.info["px_count_visib"] == labels.astype(bool).sum()

    occluder = DrawItem(
        "box", np.eye(3), np.array([25.0, 0.0, 350.0]), DISTRACTOR_LABEL, np.full(3, 0.5)
    )
    scene = [placed(target), placed(occluder, 40.0, None)]
    drawn_alone = renderer.render_silhouette(K_TEST, target, (0, 0, 320, 240))
    # Occluder drawn first too: its depth must not stop the target's hidden fragments
    # from reaching the coverage bits (no early depth test).
    for order in ([target, occluder], [occluder, target]):
        _, labels, coverage = renderer.render(K_TEST, order, LIGHT)
        (hidden,) = instance_masks(renderer, K_TEST, scene, labels, coverage, CORNERS)
        assert 0.05 < hidden.info["visib_fract"] < 0.95
        assert hidden.info["px_count_all"] == alone.info["px_count_all"]
        assert np.array_equal(hidden.full, alone.full)
        assert np.array_equal(hidden.full, drawn_alone)  # coverage bits == solo render
        assert not np.any(hidden.visible & ~hidden.full)


def test_truncated_object_counts_pixels_outside_the_image(any_margin_renderer) -> None:
    renderer = any_margin_renderer
    item = tilted((-265.0, 0.0, 500.0))  # centre projects left of the image
    _, labels, coverage = renderer.render(K_TEST, [item], LIGHT)
    (cut,) = instance_masks(renderer, K_TEST, [placed(item)], labels, coverage, CORNERS)
    # The same view with the principal point moved 200 px right: all of it inside.
    _, whole, _ = renderer.render(shifted_intrinsics(K_TEST, -200, 0), [item], LIGHT)
    assert whole[:, 0].sum() == 0 and (whole > 0).sum() > (labels > 0).sum()
    assert cut.info["px_count_all"] == (whole > 0).sum()
    assert cut.info["bbox_obj"][0] < 0
    assert cut.info["bbox_obj"][0] + 200 == np.nonzero((whole > 0).any(axis=0))[0][0]
    assert 0.0 < cut.info["visib_fract"] < 1.0


def test_back_face_culling_changes_no_pixel(renderer) -> None:
    from bislim6d.export.synth.renderer import is_closed_and_outward
    from bislim6d.runtime.ply import Mesh

    box = coloured_box((60.0, 40.0, 80.0))
    assert is_closed_and_outward(box)
    assert not is_closed_and_outward(
        Mesh(box.vertices, box.faces[:, ::-1], box.colors, box.normals)
    )
    assert not is_closed_and_outward(Mesh(box.vertices, box.faces[:-1], box.colors, box.normals))
    renderer.add_mesh("box_nocull", box, cull=False)
    for t in [(0.0, 0.0, 500.0), (-55.0, 38.0, 430.0)]:
        culled = renderer.render(K_TEST, [tilted(t)], LIGHT)
        item = tilted(t)
        item.key = "box_nocull"
        plain = renderer.render(K_TEST, [item], LIGHT)
        for a, b in zip(culled, plain, strict=True):
            assert np.array_equal(a, b)


def test_an_instance_wholly_off_the_canvas_has_empty_masks(renderer) -> None:
    """Its silhouette window is clamped to nothing (a GL read of it used to crash)."""
    far_left = tilted((-3000.0, 0.0, 500.0))
    _, labels, coverage = renderer.render(K_TEST, [far_left], LIGHT)
    assert renderer.render_silhouette(K_TEST, far_left, (-320, 0, -5, 40)).shape == (40, 0)
    (masks,) = instance_masks(renderer, K_TEST, [placed(far_left)], labels, coverage, CORNERS)
    assert masks.info["px_count_all"] == masks.info["px_count_visib"] == 0
    assert not masks.full.any()
