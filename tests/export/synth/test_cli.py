"""``bislim6d synth`` end to end on a generated box mesh: BOP round trip, seeds, resume."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from bislim6d.runtime.bop import BopDataset
from bislim6d.runtime.cli import cli
from bislim6d.runtime.keypoints import project

ARGS = ["--n", "4", "--size", "160x120", "--workers", "1", "--quiet", "--scene-size", "3"]


def run_synth(*args: str) -> None:
    result = CliRunner().invoke(cli, ["synth", *map(str, args)], catch_exceptions=False)
    assert result.exit_code == 0, result.output


def tree_bytes(root: Path) -> dict[str, bytes]:
    skip = {"synth_settings.json"}  # holds the absolute output-independent settings only
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and p.name not in skip
    }


@pytest.fixture
def dataset(renderer, box_ply: Path, tmp_path: Path) -> Path:
    out = tmp_path / "out"
    run_synth(box_ply, out, *ARGS, "--objects-per-image", "2-3", "--distance", "300-500")
    return out


def test_output_round_trips_through_the_bop_reader(dataset: Path) -> None:
    data = BopDataset(dataset)
    assert len(data) == 4 and sorted({f.scene_id for f in data}) == [0, 1]
    box = data.objects[1]
    assert box.diameter == pytest.approx(np.sqrt(60**2 + 40**2 + 80**2), rel=1e-6)
    assert np.allclose(box.box_size, [60, 40, 80], atol=1e-4)
    instances = 0
    for frame in data:
        image = cv2.imread(str(frame.rgb_path))
        assert image.shape == (120, 160, 3)
        for gt in frame.gt:
            instances += 1
            full = (
                cv2.imread(str(frame.mask_path(gt.inst, visible=False)), cv2.IMREAD_GRAYSCALE) > 0
            )
            visible = cv2.imread(str(frame.mask_path(gt.inst)), cv2.IMREAD_GRAYSCALE) > 0
            assert visible.any() and not np.any(visible & ~full)
            x, y, w, h = gt.bbox_visib
            ys, xs = np.nonzero(visible)
            assert (xs.min(), ys.min(), xs.max(), ys.max()) == (
                x,
                y,
                x + w,
                y + h,
            )  # BOP: w = max - min
            centre = project(box.keypoints[:1], gt.R, gt.t, frame.K)[0]
            bx, by, bw, bh = gt.bbox_obj
            assert bx - 1 <= centre[0] <= bx + bw + 1 and by - 1 <= centre[1] <= by + bh + 1
            assert 0 < gt.visib_fract <= 1
    assert instances >= 4


def test_seeded_run_is_reproducible(dataset: Path, box_ply: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    run_synth(box_ply, again, *ARGS, "--objects-per-image", "2-3", "--distance", "300-500")
    assert tree_bytes(again) == tree_bytes(dataset)
    other = tmp_path / "other"
    run_synth(
        box_ply, other, *ARGS, "--objects-per-image", "2-3", "--distance", "300-500", "--seed", "1"
    )
    assert tree_bytes(other) != tree_bytes(dataset)


def test_resume_redoes_only_missing_work(dataset: Path, box_ply: Path) -> None:
    before = tree_bytes(dataset)
    scene_one = dataset / "train_pbr" / "000001"
    for name in ("scene_gt.json", "scene_camera.json", "scene_gt_info.json"):
        (scene_one / name).unlink()
    (scene_one / "rgb" / "000000.jpg").unlink()
    run_synth(box_ply, dataset, *ARGS, "--objects-per-image", "2-3", "--distance", "300-500")
    assert tree_bytes(dataset) == before


def test_refuses_other_settings_in_the_same_folder(dataset: Path, box_ply: Path) -> None:
    result = CliRunner().invoke(cli, ["synth", str(box_ply), str(dataset), *ARGS, "--seed", "7"])
    assert result.exit_code != 0 and "other settings" in str(result.exception)


def test_two_workers_give_the_same_images(dataset: Path, box_ply: Path, tmp_path: Path) -> None:
    pooled = tmp_path / "pooled"
    args = [a if a != "1" else "2" for a in ARGS]  # --workers 2
    run_synth(box_ply, pooled, *args, "--objects-per-image", "2-3", "--distance", "300-500")
    assert tree_bytes(pooled) == tree_bytes(dataset)


def test_single_mesh_in_metres(renderer, tmp_path: Path) -> None:
    from synth_helpers import coloured_box

    from bislim6d.runtime.ply import read_ply, write_ply

    mesh = coloured_box((60.0, 40.0, 80.0))
    mesh.vertices = mesh.vertices / 1000.0
    write_ply(tmp_path / "box_m.ply", mesh)
    out = tmp_path / "m"
    run_synth(tmp_path / "box_m.ply", out, *ARGS, "--unit", "m", "--n", "1")
    info = json.loads((out / "models" / "models_info.json").read_text())["1"]
    assert info["size_z"] == pytest.approx(80.0, rel=1e-5)
    assert np.ptp(read_ply(out / "models" / "obj_000001.ply").vertices[:, 2]) == pytest.approx(
        80.0, rel=1e-5
    )


def test_bad_input_is_one_clear_error(tmp_path: Path) -> None:
    (tmp_path / "models").mkdir()
    result = CliRunner().invoke(
        cli, ["synth", str(tmp_path / "models"), str(tmp_path / "o"), "--n", "1"]
    )
    assert result.exit_code != 0 and "no obj_XXXXXX.ply" in str(result.exception)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--objects-per-image", "5-2"], "MIN <= MAX"),
        (["--size", "64"], "expected WxH"),
        (["--objects", "2"], "selects none"),
        (["--distance", "10-100"], "closer than 50 mm"),
    ],
)
def test_bad_options_name_the_problem(box_ply: Path, tmp_path: Path, extra, message) -> None:
    result = CliRunner().invoke(cli, ["synth", str(box_ply), str(tmp_path / "o"), *extra])
    assert result.exit_code != 0
    assert message in result.output + str(result.exception)


def test_camera_size_must_match_the_camera_file(box_ply: Path, tmp_path: Path) -> None:
    camera = tmp_path / "camera.json"
    camera.write_text(
        json.dumps({"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": 480})
    )
    result = CliRunner().invoke(
        cli,
        ["synth", str(box_ply), str(tmp_path / "o"), "--camera", str(camera), "--size", "320x240"],
    )
    assert result.exit_code != 0 and "640x480" in str(result.exception)


def test_refuses_a_folder_that_is_not_a_synth_output(box_ply: Path, tmp_path: Path) -> None:
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "notes.txt").write_text("mine")
    result = CliRunner().invoke(cli, ["synth", str(box_ply), str(tmp_path / "o"), "--n", "1"])
    assert result.exit_code != 0 and "not a synth output" in str(result.exception)
    assert (tmp_path / "o" / "notes.txt").read_text() == "mine"


def test_a_worker_that_cannot_start_stops_the_run(box_ply: Path, tmp_path: Path) -> None:
    (tmp_path / "bg").mkdir()
    (tmp_path / "bg" / "broken.jpg").write_bytes(b"not an image")
    args = ["synth", str(box_ply), str(tmp_path / "o"), "--n", "2", "--workers", "2", "--quiet"]
    result = CliRunner().invoke(cli, [*args, "--backgrounds", str(tmp_path / "bg")])
    assert result.exit_code != 0 and "broken.jpg: could not decode" in str(result.exception)


@pytest.fixture
def two_box_models(tmp_path: Path) -> Path:
    """A BOP models folder with two boxes of different shapes (obj 1 and obj 2)."""
    from synth_helpers import coloured_box

    from bislim6d.runtime.ply import write_ply

    models = tmp_path / "models"
    models.mkdir()
    write_ply(models / "obj_000001.ply", coloured_box((60.0, 40.0, 80.0)))
    write_ply(models / "obj_000002.ply", coloured_box((120.0, 50.0, 30.0)))
    return models


def test_tabletop_ground_truth_matches_the_masks(renderer, two_box_models, tmp_path) -> None:
    out = tmp_path / "table"
    run_synth(two_box_models, out, *ARGS, "--n", "6", "--size", "320x240")
    settings = json.loads((out / "synth_settings.json").read_text())
    assert settings["scene"]["mode"] == "tabletop"
    data = BopDataset(out)
    seen = 0
    for frame in data:
        ids = [gt.obj_id for gt in frame.gt]
        assert len(set(ids)) == len(ids)  # two objects, 1-2 per image: never twice
        for gt in frame.gt:
            full = cv2.imread(str(frame.mask_path(gt.inst, visible=False)), cv2.IMREAD_GRAYSCALE)
            visible = cv2.imread(str(frame.mask_path(gt.inst)), cv2.IMREAD_GRAYSCALE) > 0
            assert not np.any(visible & (full == 0))
            # A box's centre projects inside its silhouette whatever the pose.
            u, v = np.rint(project(data.objects[gt.obj_id].keypoints[:1], gt.R, gt.t, frame.K)[0])
            if 0 <= u < 320 and 0 <= v < 240:
                assert full[int(v), int(u)] > 0
                seen += 1
    assert seen >= 4


def test_tabletop_options(box_ply: Path, tmp_path: Path) -> None:
    base = ["synth", str(box_ply), str(tmp_path / "o"), "--n", "1", "--quiet"]
    for extra, message in [
        (["--scene", "float", "--elevation", "20-60"], "only with --scene tabletop"),
        (["--elevation", "20-95"], "above 90"),
        (["--distractor-meshes", str(tmp_path / "none")], "mesh folder not found"),
        (["--scene", "float", "--sequence", "3"], "only with --scene tabletop"),
        (["--sequence", "3", "--scene-size", "4"], "differs from --sequence 3"),
    ]:
        result = CliRunner().invoke(cli, [*base, *extra])
        assert result.exit_code != 0 and message in result.output + str(result.exception)


def test_distractor_meshes_and_float_settings(renderer, box_ply, two_box_models, tmp_path) -> None:
    out = tmp_path / "with_meshes"
    run_synth(box_ply, out, *ARGS, "--n", "2", "--distractor-meshes", two_box_models)
    settings = json.loads((out / "synth_settings.json").read_text())
    assert len(settings["scene"]["distractor_meshes"]) == 2
    floating = tmp_path / "float"
    run_synth(box_ply, floating, *ARGS, "--n", "1", "--scene", "float")
    scene = json.loads((floating / "synth_settings.json").read_text())["scene"]
    assert "mode" not in scene and scene["objects_per_image"] == [3, 8]  # as before tabletop


def relative_poses(frame) -> list[tuple[np.ndarray, np.ndarray]]:
    """(R (3, 3), t (3,) mm) of every later instance in the first one's frame."""
    first = frame.gt[0]
    return [(first.R.T @ g.R, first.R.T @ (g.t - first.t)) for g in frame.gt[1:]]


def test_sequences_are_still_scenes_seen_by_a_moving_camera(renderer, box_ply, tmp_path) -> None:
    out = tmp_path / "seq"
    args = ["--n", "8", "--size", "160x120", "--workers", "1", "--quiet"]
    run_synth(box_ply, out, *args, "--sequence", "4", "--objects-per-image", "2-2")
    run_synth(box_ply, out, *args, "--sequence", "4", "--objects-per-image", "2-2")  # resumes
    assert json.loads((out / "synth_settings.json").read_text())["sequence_frames"] == 4
    data = BopDataset(out)
    scenes = sorted({f.scene_id for f in data})
    assert scenes == [0, 1] and len(data) == 8
    compared = 0
    for scene in scenes:
        frames = sorted((f for f in data if f.scene_id == scene), key=lambda f: f.im_id)
        both = [f for f in frames if len(f.gt) == 2]  # the same two boxes in the same order
        for a, b in zip(both, both[1:], strict=False):
            (Ra, ta), (Rb, tb) = relative_poses(a)[0], relative_poses(b)[0]
            assert np.allclose(Ra, Rb, atol=1e-4) and np.allclose(ta, tb, atol=1e-2)  # still
            step = np.linalg.norm(a.gt[0].t - b.gt[0].t) / (b.im_id - a.im_id)
            assert 0.1 < step < 30.0  # the camera moves, a little per frame
            compared += 1
    assert compared >= 2
