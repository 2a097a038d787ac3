"""Table-top scenes: resting on the plane, no interpenetration, subsets, camera, texture axes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from synth_helpers import coloured_box

from bislim6d.export.synth.objects import SynthObject
from bislim6d.export.synth.placement import (
    Footprint,
    footprints_overlap,
    rest_poses,
    resting_transform,
)
from bislim6d.export.synth.primitives import PRIMITIVES, TEXTURED_PRIMITIVES
from bislim6d.export.synth.tabletop import (
    TabletopAssets,
    TabletopConfig,
    restable,
    sample_tabletop,
)
from bislim6d.export.synth.textures import TextureBank
from bislim6d.runtime.ply import Mesh

#: Off-centre boxes (mm): model origins away from the box centre, as in real meshes.
SIZES = [(60.0, 40.0, 80.0), (110.0, 30.0, 25.0), (30.0, 35.0, 140.0), (70.0, 70.0, 50.0)]
OFFSETS = [(15.0, -7.0, 20.0), (0.0, 0.0, 0.0), (-5.0, 9.0, -30.0), (3.0, 3.0, 3.0)]


def off_centre_box(size, offset) -> Mesh:
    mesh = coloured_box(size)
    return Mesh(mesh.vertices + np.asarray(offset), mesh.faces, mesh.colors, mesh.normals)


@pytest.fixture(scope="module")
def assets() -> TabletopAssets:
    objects, restables = [], []
    for obj_id, (size, offset) in enumerate(zip(SIZES, OFFSETS, strict=True), start=1):
        mesh = off_centre_box(size, offset)
        r = restable(str(obj_id), mesh)
        objects.append(SynthObject(obj_id, mesh, {}, r.radius, r.centre))
        restables.append(r)
    extra = [restable("distractor_0", off_centre_box((50.0, 20.0, 90.0), (4.0, 0.0, 0.0)))]
    return TabletopAssets(objects, restables, extra, TextureBank([], seed=0, size=32))


def world_vertices(p, R_wc, t_wc, meshes: dict[str, np.ndarray]) -> np.ndarray:
    """Vertices (N, 3) of a placed item in the table frame (z up, mm)."""
    cam = (meshes[p.item.key] * p.item.scale) @ p.item.R.T + p.item.t
    return (cam - t_wc) @ R_wc  # R_wc^T (x - t)


def item_meshes(assets: TabletopAssets) -> dict[str, np.ndarray]:
    meshes = {str(o.obj_id): o.mesh.vertices for o in assets.objects}
    meshes["distractor_0"] = off_centre_box((50.0, 20.0, 90.0), (4.0, 0.0, 0.0)).vertices
    meshes |= {k: make().mesh.vertices for k, make in TEXTURED_PRIMITIVES.items()}
    meshes["sphere"] = PRIMITIVES["sphere"]().vertices
    return meshes


def test_box_rests_on_every_face_and_a_ball_only_upright() -> None:
    box = off_centre_box((60.0, 40.0, 80.0), (15.0, -7.0, 20.0))
    poses = rest_poses(box.vertices, box.faces)
    assert len(poses) == 6 and np.allclose(poses[0].R, np.eye(3))
    rng = np.random.default_rng(0)
    for pose in poses:
        footprint = Footprint(rng.uniform(-100, 100, 2), pose.half, float(rng.uniform(0, 6)))
        R, t = resting_transform(pose, footprint)
        placed = box.vertices @ R.T + t
        assert placed[:, 2].min() == pytest.approx(0.0, abs=1e-9)
        # The footprint rectangle holds the projection of every vertex.
        local = (placed[:, :2] - footprint.centre) @ footprint.axes.T
        assert np.all(np.abs(local) <= footprint.half + 1e-9)
    ball = PRIMITIVES["sphere"]()
    assert len(rest_poses(ball.vertices * 80.0, ball.faces)) == 1


def test_separating_axis_test_agrees_with_polygon_intersection() -> None:
    rng = np.random.default_rng(1)
    disagreements = 0
    for _ in range(400):
        a, b = (
            Footprint(rng.uniform(-60, 60, 2), rng.uniform(5, 50, 2), float(rng.uniform(0, 6)))
            for _ in range(2)
        )
        area, _ = cv2.intersectConvexConvex(
            a.corners().astype(np.float32), b.corners().astype(np.float32)
        )
        disagreements += footprints_overlap(a, b) != (area > 1e-3)
    assert disagreements == 0
    touching = (
        Footprint(np.zeros(2), np.ones(2), 0.0),
        Footprint(np.array([2.5, 0]), np.ones(2), 0.0),
    )
    assert not footprints_overlap(*touching) and footprints_overlap(*touching, gap=1.0)


def test_scenes_rest_on_the_table_without_interpenetrating(assets) -> None:
    cfg = TabletopConfig(objects_per_image=(1, 4))  # assets hold a distractor mesh
    meshes = item_meshes(assets)
    for index in range(40):
        scene = sample_tabletop(np.random.default_rng([5, index]), cfg, assets)
        things = [p for p in scene.placed if p.item.key != "plane"]
        table = next(p for p in scene.placed if p.item.key == "plane")
        hulls = []
        for p in things:
            world = world_vertices(p, scene.R_wc, scene.t_wc, meshes)
            assert world[:, 2].min() == pytest.approx(0.0, abs=1e-6), p.item.key
            hulls.append(cv2.convexHull(world[:, :2].astype(np.float32)))
        # Projections of the actual vertices onto the table never overlap.
        for i in range(len(hulls)):
            for j in range(i):
                area, _ = cv2.intersectConvexConvex(hulls[i], hulls[j])
                assert area < 1e-3, (index, things[i].item.key, things[j].item.key)
        # Everything stands on the table plane (z = 0 there, within its rectangle).
        corners = world_vertices(table, scene.R_wc, scene.t_wc, meshes)
        assert np.allclose(corners[:, 2], 0.0, atol=1e-6)
        outline = cv2.convexHull(corners[:, :2].astype(np.float32))
        for hull in hulls:
            for x, y in hull.reshape(-1, 2):
                assert cv2.pointPolygonTest(outline, (float(x), float(y)), True) >= -1e-2


def test_camera_on_the_upper_hemisphere_at_the_configured_range(assets) -> None:
    cfg = TabletopConfig(
        objects_per_image=(1, 4), distance_mm=(600.0, 1300.0), elevation_deg=(20.0, 70.0)
    )
    for index in range(60):
        scene = sample_tabletop(np.random.default_rng([6, index]), cfg, assets)
        camera = -scene.R_wc.T @ scene.t_wc  # camera centre in the table frame
        axis = scene.R_wc[2]  # viewing direction in the table frame
        elevation = np.degrees(np.arcsin(-axis[2]))
        assert 20.0 - 1e-6 <= elevation <= 70.0 + 1e-6 and camera[2] > 0
        # It looks at a point 0-80 mm above the table from 600-1300 mm away.
        along_axis_to_table = camera[2] / -axis[2]
        slack = 80.0 / np.sin(np.radians(elevation))
        assert 600.0 - 1e-6 <= along_axis_to_table <= 1300.0 + slack + 1e-6
        # The roll is small: the table's up points up in the image (negative v).
        assert (scene.R_wc @ np.array([0.0, 0.0, 1.0]))[1] < 0


def test_random_subsets_of_distinct_objects(assets) -> None:
    cfg = TabletopConfig(objects_per_image=(1, 4), distractors=(0, 0))
    counts = set()
    for index in range(80):
        scene = sample_tabletop(np.random.default_rng([7, index]), cfg, assets)
        ids = [p.obj_id for p in scene.placed if p.obj_id is not None]
        labels = [p.item.label for p in scene.placed if p.obj_id is not None]
        assert len(set(ids)) == len(ids) and labels == list(range(1, len(ids) + 1))
        counts.add(len(ids))
    assert {1, 4} <= counts


def test_same_seed_same_scene(assets) -> None:
    cfg = TabletopConfig(objects_per_image=(1, 4))

    def poses(seed):
        scene = sample_tabletop(np.random.default_rng([9, seed]), cfg, assets)
        return [np.r_[p.item.R.ravel(), p.item.t, p.item.tint] for p in scene.placed]

    assert all(np.array_equal(a, b) for a, b in zip(poses(3), poses(3), strict=True))
    assert len(poses(3)) != len(poses(4)) or not np.array_equal(poses(3)[0], poses(4)[0])


@pytest.mark.parametrize("name", ["textured_box", "textured_cylinder"])
def test_textured_primitives_are_closed_and_map_millimetres(name: str) -> None:
    from bislim6d.export.synth.objects import vertex_normals
    from bislim6d.export.synth.renderer import is_closed_and_outward

    textured = TEXTURED_PRIMITIVES[name]()
    mesh = textured.mesh
    assert is_closed_and_outward(mesh)
    normals = vertex_normals(mesh.vertices, mesh.faces)
    assert np.all((normals * mesh.normals).sum(axis=1) > 0)  # stored normals point outward
    # Texture coordinates (mm) of a scaled copy: edge lengths along the surface match.
    scale = np.array([80.0, 80.0, 150.0])
    uv = np.stack([textured.tex[:, :3] @ scale, textured.tex[:, 3:] @ scale], axis=1)
    tri = mesh.faces[0]
    a, b = (mesh.vertices[tri[1]] - mesh.vertices[tri[0]]) * scale, uv[tri[1]] - uv[tri[0]]
    assert np.linalg.norm(a) == pytest.approx(np.linalg.norm(b), rel=0.02)
