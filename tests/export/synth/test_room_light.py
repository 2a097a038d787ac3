"""Room lighting: ground truth independent of shading, soft shadows, textures, lights."""

from __future__ import annotations

import numpy as np
import pytest
from synth_helpers import K_TEST

from bislim6d.export.synth.geometry import look_at_rotation
from bislim6d.export.synth.renderer import (
    DENSE_FACES,
    DISTRACTOR_LABEL,
    DrawItem,
    Lighting,
    Material,
    RoomLighting,
)
from bislim6d.runtime.keypoints import project

FLAT = Lighting(np.array([0.0, 0.0, -1.0]), np.full(3, 0.7), np.full(3, 0.3))
#: A camera 700 mm from the table origin, 55 degrees up, looking at it (table -> camera).
R_WC = look_at_rotation(
    -np.array([np.cos(np.radians(55)), 0.0, np.sin(np.radians(55))]), np.array([0, 0, 1.0])
)
T_WC = -R_WC @ (700.0 * np.array([np.cos(np.radians(55)), 0.0, np.sin(np.radians(55))]))
WHITE = Material(layer=0, tex_transform=np.array([[0.01, 0, 0], [0, 0.01, 0]]), specular=0.0)


def to_camera(R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return R_WC @ R, R_WC @ t + T_WC


def table(material: Material = WHITE) -> DrawItem:
    R, t = to_camera(np.eye(3), np.zeros(3))
    return DrawItem(
        "plane", R, t, DISTRACTOR_LABEL, np.array([1500.0, 1500.0, 1.0]), material=material,
        casts_shadow=False,
    )  # fmt: skip


def standing_box(x: float = 0.0, label: int = 1, casts: bool = True) -> DrawItem:
    R, t = to_camera(np.eye(3), np.array([x, 0.0, 40.0]))  # the 60 x 40 x 80 mm box
    return DrawItem("box", R, t, label, casts_shadow=casts)


def room(towards_table: np.ndarray, penumbra: float = 3.0, ambient: float = 0.15) -> RoomLighting:
    """One white light shining along ``towards_table`` (table frame), plus ambient."""
    d = np.asarray(towards_table, float) / np.linalg.norm(towards_table)
    return RoomLighting(
        directions=(R_WC @ -d)[None],
        colors=np.full((1, 3), 0.8),
        ambient_up=np.full(3, ambient),
        ambient_down=np.full(3, ambient),
        up=R_WC[:, 2].copy(),
        penumbra_mm=penumbra,
    )


def pixel(point_table: np.ndarray) -> tuple[int, int]:
    """(row, column) of a table-frame point."""
    u, v = project(np.asarray(point_table, float)[None], R_WC, T_WC, K_TEST)[0]
    return int(round(v)), int(round(u))


def test_labels_and_coverage_do_not_depend_on_the_lighting(room_renderer) -> None:
    ball_t = to_camera(np.eye(3), np.array([-20.0, 90.0, 70.0]))
    items = [
        standing_box(),
        DrawItem("ball", *ball_t, 2),
        DrawItem("textured_cylinder", *to_camera(np.eye(3), np.array([90.0, -60, 50])),
                 DISTRACTOR_LABEL, np.array([60.0, 60.0, 100.0]), material=WHITE),
        table(),
    ]  # fmt: skip
    # The dense ball (60 x 80 quads) is lit per vertex, the rest per pixel.
    assert DENSE_FACES < 2 * 60 * 80
    assert room_renderer._vaos["ball"][1].program is room_renderer.room_vertex
    _, flat_labels, flat_coverage = room_renderer.render(K_TEST, items, FLAT)
    rgb, labels, coverage = room_renderer.render(K_TEST, items, room([-0.3, 0.4, -1.0]))
    assert np.array_equal(labels, flat_labels)
    assert np.array_equal(coverage, flat_coverage)
    assert {1, 2, DISTRACTOR_LABEL} <= set(np.unique(labels))
    assert rgb[labels == 2].mean() > 20  # the per-vertex-lit ball is shaded, not black


def test_an_object_shadows_the_table_on_the_side_away_from_the_light(room_renderer) -> None:
    light = np.array([0.0, -1.0, -1.2])  # from +y, above: shadows fall towards -y
    centre = np.array([0.0, 0.0, 40.0])
    shadowed = centre + light * (centre[2] / -light[2])  # where the box centre's shadow falls
    mirrored = shadowed * np.array([1, -1, 0])  # as far on the lit side
    scene = [standing_box(), table()]
    rgb, labels, _ = room_renderer.render(K_TEST, scene, room(light))
    dark, lit = rgb[pixel(shadowed)].mean(), rgb[pixel(mirrored)].mean()
    assert labels[pixel(shadowed)] == labels[pixel(mirrored)] == DISTRACTOR_LABEL
    assert dark < 0.45 * lit
    # Without the box casting, the same table pixel is as bright as the lit side.
    rgb, _, _ = room_renderer.render(K_TEST, [standing_box(casts=False), table()], room(light))
    assert rgb[pixel(shadowed)].mean() == pytest.approx(lit, abs=3)
    # A wider penumbra softens the shadow's edge: along a line on the table from the
    # shadow out into the light, brightness changes in smaller steps.
    line = [pixel(shadowed + [x, 0.0, 0.0]) for x in np.linspace(-70.0, 70.0, 41)]
    steps = {}
    for penumbra in (2.0, 40.0):
        rgb, _, _ = room_renderer.render(K_TEST, scene, room(light, penumbra=penumbra))
        profile = np.array([rgb[p].mean() for p in line])
        steps[penumbra] = np.abs(np.diff(profile)).max()
        assert profile.max() - profile.min() > 40
    assert steps[40.0] < 0.6 * steps[2.0]


def test_textures_follow_the_material(room_renderer) -> None:
    light = room([0.0, 0.0, -1.0], ambient=0.3)
    plain, labels, _ = room_renderer.render(K_TEST, [table()], light)
    checker = Material(layer=1, tex_transform=np.array([[0.01, 0, 0], [0, 0.01, 0]]))
    checked, _, _ = room_renderer.render(K_TEST, [table(checker)], light)
    on_table = labels == DISTRACTOR_LABEL
    assert on_table.mean() > 0.5
    assert plain[on_table].std() < 3 < checked[on_table].std()
    untextured = Material(layer=-1, specular=0.0)
    tinted = table(untextured)
    tinted.tint = np.array([1.0, 0.0, 0.0])
    red, _, _ = room_renderer.render(K_TEST, [tinted], light)
    assert red[on_table][:, 1:].max() == 0 and red[on_table][:, 0].min() > 50


def test_more_lights_add_light_and_colour(room_renderer) -> None:
    one = room([0.3, 0.2, -1.0])
    two = room([0.3, 0.2, -1.0])
    two.directions = np.vstack([one.directions, R_WC @ np.array([0.5, 0.0, 0.8])])
    two.colors = np.vstack([one.colors, [[0.0, 0.0, 0.3]]])
    a, labels, _ = room_renderer.render(K_TEST, [table()], one)
    b, _, _ = room_renderer.render(K_TEST, [table()], two)
    on_table = labels == DISTRACTOR_LABEL
    assert np.all(b[on_table][:, 2] >= a[on_table][:, 2])
    assert b[on_table][:, 2].mean() > a[on_table][:, 2].mean() + 20
    assert np.array_equal(a[on_table][:, 0], b[on_table][:, 0])  # blue light adds no red
