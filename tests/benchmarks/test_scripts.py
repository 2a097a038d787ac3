"""The benchmark scripts run end to end on their smallest settings and write well-formed tables."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from bislim6d.export.nn.model import NETWORKS
from bislim6d.runtime.bop import BopDataset
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.evaluation import counted_instances, read_targets
from bislim6d.runtime.image import read_image

SCRIPTS = Path(__file__).resolve().parents[2] / "benchmarks"
#: The bislim6d command of this interpreter (the CI's venv puts none on PATH).
CLI = [sys.executable, "-c", "from bislim6d.runtime.cli import main; main()"]


def run_script(name: str, *args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, str(SCRIPTS / name), *args]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


def test_model_table(tmp_path):
    run_script("model_table.py", "--out", str(tmp_path), "--sizes", "64", "96")
    record = json.loads((tmp_path / "model_table.json").read_text())
    rows = {(r["network"], r["size"]): r for r in record["rows"]}
    assert len(rows) == 3 * len(NETWORKS)  # every network at 3 sizes
    nano = rows[("bislim", "n")]
    assert 0 < nano["gflops"]["64"] < nano["gflops"]["96"]
    assert rows[("bislim", "s")]["params"] > nano["params"]
    assert (tmp_path / "model_table.md").read_text().count("\n| ") == 1 + len(rows)  # + header


def test_speed_quick_writes_a_table(tmp_path):
    images = tmp_path / "images"
    images.mkdir()
    rng = np.random.default_rng(0)
    for i in range(3):
        cv2.imwrite(str(images / f"{i}.png"), rng.integers(0, 256, (480, 640, 3), np.uint8))
    out = tmp_path / "out"
    args = ["--quick", "--out", str(out), "--images", str(images), "--calib", str(images)]
    run_script("speed.py", *args, "--budget", "0.05", "--shipped", str(tmp_path / "none"))
    record = json.loads((out / "speed.json").read_text())
    assert [(r["model"], r["precision"], r["threads"]) for r in record["rows"]] == [
        ("bislim-n", "fp32", 1),
        ("bislim-n", "int8", 1),
    ]
    for row in record["rows"]:
        assert row["input"] == [320, 320] and row["runs"] >= 10
        assert row["network_ms"]["p90"] >= row["network_ms"]["median"] > 0
        assert 0 < row["peak_fraction"] < 2 and row["fps_8_objects"] > 0
    assert record["machine"]["cores"] >= 1
    text = (out / "speed.md").read_text()
    assert text.count("| bislim-n | untrained | 320x320 |") == 2 and "## Targets" in text


def test_speed_counts_the_shipped_model_with_its_own_backbone_and_heads(tmp_path):
    """The shipped Lite0 pair is costed as Lite0 with direct heads (3.55 M params, 5.31
    GFLOPs at 640x480, models/README.md), not as the CSPDarknet nano of the same size."""
    sys.path.insert(0, str(SCRIPTS))
    try:
        from speed_models import shipped_models
    finally:
        sys.path.remove(str(SCRIPTS))
    (model,) = shipped_models(SCRIPTS.parent / "models", tmp_path, tmp_path)
    assert model.name == "bislim-n (efficientnet-lite0)" and model.int8.name.endswith("_int8.onnx")
    assert round(model.params / 1e6, 2) == 3.55 and round(model.gflops, 2) == 5.31


def test_error_breakdown_on_real_val_frames(tmp_path, lmo_dir):
    model = SCRIPTS.parent / "models" / "bislim6d_lmo_lite0_dev100.onnx"
    args = ["--lmo", str(lmo_dir), "--frames", "1", "--threads", "1", "--out", str(tmp_path)]
    run_script("error_breakdown.py", str(model), *args)
    record = json.loads((tmp_path / "error_breakdown.json").read_text())
    per_object, overall = record["per_object"], record["all"]
    assert overall["n"] == sum(s["n"] for s in per_object.values()) > 0
    rates = ("add", "add_true_depth", "add_true_rotation", "add_object_depth_scale")
    for summary in [overall, *per_object.values()]:
        assert (
            summary["depth_ratio_q1"] <= summary["depth_ratio_median"] <= summary["depth_ratio_q3"]
        )
        assert 0.5 < summary["depth_ratio_median"] < 2
        assert all(0 <= summary[k] <= 100 for k in rates)
    for summary in per_object.values():  # one instance each: its scale is its own depth ratio
        assert summary["n"] == 1 and summary["add_object_depth_scale"] == summary["add_true_depth"]
    assert record["split_file"] == "val_blocks.txt"
    assert (tmp_path / "error_breakdown.md").read_text().count("\n| ") == len(per_object) + 2


def test_error_breakdown_rescores_at_the_true_depth_and_at_one_scale_per_object():
    sys.path.insert(0, str(SCRIPTS))
    try:
        from error_breakdown import Posed, rows_of
    finally:
        sys.path.remove(str(SCRIPTS))
    cube = np.array([[x, y, z] for x in (-50, 50) for y in (-50, 50) for z in (-50, 50)], float)
    eye, t_gt = np.eye(3), np.array([0.0, 0.0, 1000.0])

    def posed(obj_id: int, z_est: float) -> Posed:  # 10 mm limit; depth off by z_est - 1000
        return Posed(obj_id, eye, np.array([0, 0, z_est]), eye, t_gt, cube, False, 10.0)

    # object 1 at depth ratios 1.05, 1.05, 1.0: its median scale 1.05 rights the first two
    # (50 mm off -> 0) and wrongs the third (1000 / 1.05: 47.6 mm off); object 2 at 1.005
    rows = rows_of([posed(1, 1050.0), posed(1, 1050.0), posed(1, 1000.0), posed(2, 1005.0)])
    assert [r["add"] for r in rows] == [False, False, True, True]
    assert [r["add_true_depth"] for r in rows] == [True] * 4
    assert [r["add_object_depth_scale"] for r in rows] == [True, True, False, True]
    assert [round(r["depth_ratio"], 3) for r in rows] == [1.05, 1.05, 1.0, 1.005]


def test_support_plane_is_found_under_resting_cubes_and_pulls_their_depths_onto_it():
    sys.path.insert(0, str(SCRIPTS))
    try:
        from support_plane import fit_support_plane, snapped
    finally:
        sys.path.remove(str(SCRIPTS))
    rng = np.random.default_rng(1)
    up = np.array([0.0, -np.cos(0.6), -np.sin(0.6)])  # a table seen from above, tilted
    across = np.cross(up, [1.0, 0.0, 0.0])
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    cubes, t_true = [], []
    for i in range(6):  # 80 mm cubes standing on the plane up . x = -400 mm
        R = cv2.Rodrigues(up * rng.uniform(0, 6))[0]  # turned about the plane's normal
        base = np.array([150 * (i - 2.5), 0.0, 1000.0]) + 90 * i * across
        base += (-400 - up @ base) * up
        local = (corners - 0.5) * 80 @ R.T
        t = base - local[np.argmin(local @ up)]
        cubes.append(local)
        t_true.append(t)
    t_true = np.array(t_true)
    fitted_up, d = fit_support_plane([c + t for c, t in zip(cubes, t_true, strict=True)])
    assert np.degrees(np.arccos(fitted_up @ up)) < 0.1 and abs(d + 400) < 0.1
    t_noisy = t_true * rng.uniform(0.96, 1.04, size=(6, 1))  # depth scatter along the rays
    t_back = snapped([c + t for c, t in zip(cubes, t_noisy, strict=True)], t_noisy, up, -400.0)
    assert np.abs(t_back - t_true).max() < 1e-6
    assert np.abs(t_noisy - t_true).max() > 10


def test_support_plane_measures_the_ground_truth_and_the_simulation(tmp_path, lmo_dir):
    args = ["--lmo", str(lmo_dir), "--frames", "3", "--draws", "1", "--sigma", "0.04"]
    run_script("support_plane.py", *args, "--out", str(tmp_path))
    record = json.loads((tmp_path / "support_plane.json").read_text())
    assert record["frames"] == 3 and record["residual_mm"]["median"] < 10
    assert [(r["sigma"], r["rho"]) for r in record["rows"]] == [(0.04, 0.0), (0.04, 0.5)]
    assert all(0 <= r["before"] <= 100 and 0 <= r["after"] <= 100 for r in record["rows"])


def test_depth_fusion_reproduces_the_runtime_depth_and_scores_the_variants(tmp_path, lmo_dir):
    sys.path.insert(0, str(SCRIPTS))
    try:
        from depth_fusion import VARIANTS, frame_ratios
    finally:
        sys.path.remove(str(SCRIPTS))
    model = SCRIPTS.parent / "models" / "bislim6d_lmo_lite0_dev100.onnx"
    estimator = PoseEstimator(model, threads=1, max_per_class=1, pose="fused", refine="none")
    frame = BopDataset(lmo_dir, "test", lmo_dir / "splits" / "train_blocks.txt").frames[0]
    targets = read_targets(lmo_dir / "test_targets_bop19.json")
    ratios = frame_ratios(frame, estimator, targets, low_conf=0.1)
    detections = {d.obj_id: d for d in estimator(read_image(frame.rgb_path), camera=frame.K)}
    centres = np.asarray(estimator.spec.keypoints_3d)[:, 0]
    checked = 0
    for gt in counted_instances(frame, targets):
        if gt.obj_id not in detections:
            continue
        d = detections[gt.obj_id]
        centre = centres[list(estimator.spec.obj_ids).index(gt.obj_id)]
        runtime_ratio = (d.R @ centre + d.t)[2] / (gt.R @ centre + gt.t)[2]
        assert ratios[checked][0] == pytest.approx(runtime_ratio, rel=1e-9)
        assert len(ratios[checked]) == len(VARIANTS) and all(0.5 < r < 2 for r in ratios[checked])
        checked += 1
    assert checked == len(ratios) > 0
    run_script("depth_fusion.py", str(model), "--lmo", str(lmo_dir), "--frames", "1",
               "--out", str(tmp_path))  # fmt: skip
    record = json.loads((tmp_path / "depth_fusion.json").read_text())
    assert record["instances"] == checked and list(record["variants"]) == list(VARIANTS)


def test_int8_activations_times_each_activation_with_the_shipped_heads(tmp_path, lmo_dir):
    from bislim6d.export.nn.blocks import ACTIVATIONS

    run_script("int8_activations.py", "--threads", "1", "--rounds", "1", "--out",
               str(tmp_path), "--name", "acts")  # fmt: skip
    record = json.loads((tmp_path / "acts.json").read_text())
    assert [r["activation"] for r in record["rows"]] == list(ACTIVATIONS)
    assert all(r["fp32_ms"] > 0 and r["int8_ms"] > 0 for r in record["rows"])
    text = (tmp_path / "acts.md").read_text()
    assert record["machine"]["cpu"] in text and "--name acts --threads 1" in text


def test_region_refine_names_the_synth_command_that_remakes_its_sequences(tmp_path, lmo_dir):
    sys.path.insert(0, str(SCRIPTS))
    try:
        from _common import synth_command
    finally:
        sys.path.remove(str(SCRIPTS))
    first, second = tmp_path / "first", tmp_path / "second"
    shared = lmo_dir.parents[1]
    render = ["synth", str(lmo_dir / "models"), str(first), "--n", "2", "--sequence", "2",
              "--seed", "3", "--objects-per-image", "8-8",
              "--backgrounds", str(shared / "data" / "backgrounds"),
              "--camera", str(lmo_dir / "camera.json")]  # fmt: skip
    subprocess.run([*CLI, *render, "--quiet"], check=True, capture_output=True, timeout=300)
    command = synth_command(first).replace(str(first), str(second))
    program, *args = command.replace("../shared", str(shared)).split()
    assert program == "bislim6d"
    subprocess.run([*CLI, *args, "--quiet"], check=True, capture_output=True, timeout=300)
    frames = sorted((first / "train_pbr" / "000000" / "rgb").iterdir())
    assert len(frames) == 2
    for frame in frames:
        again = second / "train_pbr" / "000000" / "rgb" / frame.name
        assert np.array_equal(cv2.imread(str(frame)), cv2.imread(str(again)))


def test_region_refine_reproduces_sequence_only_models_apart():
    """A model with sequence rows but no val_blocks rows (it trained on val_blocks) gets
    its own reproduce line, with --sequences-only; the others are not in it."""
    sys.path.insert(0, str(SCRIPTS))
    try:
        from region_refine import report_lines
    finally:
        sys.path.remove(str(SCRIPTS))
    settings = {"scales": [1.0], "keypoint_weight": 0.1, "histogram_prior": 0.5,
                "histogram_refresh": [1]}  # fmt: skip
    rates = {"recall": 90.0, "proj_5px": 20.0, "add_s_01d": 10.0, "5cm5deg": 5.0}
    val_row = {"model": "a.onnx", "refine": "none", **settings, **rates,
               "median_depth_pct": 3.0, "median_rot_deg": 9.0}  # fmt: skip
    sequence_rows = [
        {"model": model, "sequence": root, "synth": "bislim6d synth ...", "mode": "detect",
         "frames": 30, "fps": 40.0, **settings, **rates}
        for model, root in (("a.onnx", "/s1"), ("b.onnx", "/s2"))
    ]  # fmt: skip
    args = argparse.Namespace(detect_every=10, threads=2, runs=50)
    lines = report_lines([val_row], sequence_rows, args)
    only = [line for line in lines if "--sequences-only" in line]
    assert len(only) == 1 and "b.onnx --sequence /s2 --detect-every 10" in only[0]
    assert "a.onnx" not in only[0] and "/s1" not in only[0]


def test_train_layout_compares_any_setting_against_its_first_value():
    """--compare KEY=V1,V2: speed-ups are against V1, and the reproduce line quotes the
    YAML quotes that keep ``off`` a word (unquoted, YAML reads it as false)."""
    sys.path.insert(0, str(SCRIPTS))
    try:
        from train_layout import compared, markdown
    finally:
        sys.path.remove(str(SCRIPTS))
    key, values = compared("schedule.amp='off','bf16'")
    assert (key, values) == ("schedule.amp", ["'off'", "'bf16'"])
    args = argparse.Namespace(configs=["c.yaml"], epochs=2, epoch_size=64, rounds=2, threads=2,
                              set=[], compare="schedule.amp='off','bf16'", name="train_amp",
                              key=key, values=values)  # fmt: skip
    seconds = dict(zip(values, (20.0, 10.0), strict=True))
    rows = [{"config": "c.yaml", key: value, "median_epoch_seconds": seconds[value],
             "seconds_per_step": seconds[value] / 8} for value in values]  # fmt: skip
    lines = markdown(rows, args)
    assert "--compare \"schedule.amp='off','bf16'\" --name train_amp`" in lines[2]
    assert lines[-2].endswith("| 1.00x |") and lines[-1].endswith("| 2.00x |")


def _rendered_sequence(root: Path, lmo_dir: Path, frames: int, objects: int) -> Path:
    """``root``: one rendered sequence of ``frames`` frames of ``objects`` LM-O objects."""
    render = ["synth", str(lmo_dir / "models"), str(root), "--n", str(frames), "--sequence",
              str(frames), "--seed", "3", "--objects-per-image", f"{objects}-{objects}",
              "--camera", str(lmo_dir / "camera.json"), "--quiet"]  # fmt: skip
    subprocess.run([*CLI, *render], check=True, capture_output=True, timeout=300)
    return root


def test_region_selection_scores_each_setting_on_each_set(tmp_path, lmo_dir):
    sequence = _rendered_sequence(tmp_path / "sequence", lmo_dir, frames=2, objects=8)
    model = SCRIPTS.parent / "models" / "bislim6d_lmo_lite0_dev100.onnx"
    run_script("region_selection.py", str(model), "--sequence", str(sequence), "--frames", "2",
               "--draws", "1", "--out", str(tmp_path), "--settings",
               '{"histogram_prior": 0, "histogram_refresh": []}')  # fmt: skip
    rows = json.loads((tmp_path / "region_selection.json").read_text())["rows"]
    assert [r["settings"] for r in rows] == [
        None,
        {},
        {"histogram_prior": 0, "histogram_refresh": []},
    ]
    for row in rows:
        scores = [row[name] for name in ("train_blocks", "perturbed 0", str(sequence))]
        assert all(0 <= s[k] <= 100 for s in scores for k in ("add_s_01d", "5cm5deg"))
        assert (row["refine_ms_per_object"] is None) == (row["settings"] is None)
    assert (tmp_path / "region_selection.md").read_text().count("\n| ") == 1 + len(rows)


def test_follow_selection_tracks_each_sequence_with_each_setting(tmp_path, lmo_dir):
    sequence = _rendered_sequence(tmp_path / "sequence", lmo_dir, frames=3, objects=2)
    model = SCRIPTS.parent / "models" / "bislim6d_lmo_lite0_dev100_int8.onnx"
    run_script("follow_selection.py", str(model), "--sequence", str(sequence), "--detect-every",
               "2", "--settings", '{"histogram_refresh": []}', "--out", str(tmp_path))  # fmt: skip
    rows = json.loads((tmp_path / "follow_selection.json").read_text())["rows"]
    assert [r["follow"]["histogram_refresh"] for r in rows] == [[1], []]
    for row in rows:
        assert row["frames"] == 3 and row["followed_ms"] > 0
        assert all(0 <= row[k] <= 100 for k in ("add_s_01d", "proj_5px", "5cm5deg"))
    assert (tmp_path / "follow_selection.md").read_text().count("\n| ") == 1 + len(rows)


def test_nano_model_reads_the_formerly_shipped_files_from_git(tmp_path):
    sys.path.insert(0, str(SCRIPTS))
    try:
        from _common import nano_model
    finally:
        sys.path.remove(str(SCRIPTS))
    fp32, int8 = nano_model(tmp_path), nano_model(tmp_path, int8=True)
    for path in (fp32, int8):
        spec = PoseEstimator(path).spec
        assert spec.obj_ids == [1, 5, 6, 8, 9, 10, 11, 12] and spec.direct_pose is None
    assert int8.stat().st_size < fp32.stat().st_size / 2  # the INT8 file, not a copy


def test_false_detections_counts_absent_objects_per_threshold(tmp_path, lmo_dir):
    cat_only = tmp_path / "cat_only"
    shared = lmo_dir.parents[1]
    render = ["synth", str(lmo_dir / "models"), str(cat_only), "--n", "2", "--seed", "5",
              "--objects", "6", "--objects-per-image", "1-1",
              "--backgrounds", str(shared / "data" / "backgrounds"),
              "--camera", str(lmo_dir / "camera.json"), "--quiet"]  # fmt: skip
    subprocess.run([*CLI, *render], check=True, capture_output=True, timeout=300)
    model = SCRIPTS.parent / "models" / "bislim6d_lmo_lite0_dev100_int8.onnx"
    run_script("false_detections.py", str(model), "--set", str(cat_only), "--conf", "0.05",
               "0.99", "--threads", "1", "--out", str(tmp_path), "--name", "fd")  # fmt: skip
    low, high = json.loads((tmp_path / "fd.json").read_text())["rows"]
    assert (low["conf"], high["conf"], low["frames"]) == (0.05, 0.99, 2)
    assert low["false_per_frame"] == sum(low["false_detections"].values()) / 2 > 0
    assert high["false_per_frame"] <= low["false_per_frame"]
    text = (tmp_path / "fd.md").read_text()
    assert "--objects 6 --objects-per-image 1-1" in text and text.count("\n| ") == 3


def test_depth_ranges_are_percentiles_of_the_ground_truth_depths(tmp_path):
    example = SCRIPTS.parent / "examples" / "lmo_synth"
    run_script("depth_ranges.py", "--set", f"{example}:test", "--out", str(tmp_path))
    rows = json.loads((tmp_path / "depth_ranges.json").read_text())["rows"]
    gt = json.loads((example / "test" / "000000" / "scene_gt.json").read_text())
    depths: dict[int, list[float]] = {}
    for instances in gt.values():
        for instance in instances:
            depths.setdefault(instance["obj_id"], []).append(instance["cam_t_m2c"][2])
    assert [r["obj_id"] for r in rows] == sorted(depths)
    for r in rows:
        assert r["n"] == len(depths[r["obj_id"]])
        assert r["median"] == np.median(depths[r["obj_id"]])
        assert r["p5"] <= r["median"] <= r["p95"]


def test_pose_modes_scores_each_mode_as_eval_does(tmp_path, lmo_dir):
    model = SCRIPTS.parent / "models" / "bislim6d_lmo_lite0_dev100_int8.onnx"
    run_script("pose_modes.py", str(model), "--threads", "1", "--runs", "2",
               "--out", str(tmp_path))  # fmt: skip
    rows = {r["pose"]: r for r in json.loads((tmp_path / "pose_modes.json").read_text())["rows"]}
    assert list(rows) == ["pnp", "direct", "fused"]
    evaluated = subprocess.run(
        [*CLI, "eval", str(model), str(lmo_dir), "--split", "test",
         "--split-file", str(lmo_dir / "splits" / "val_blocks.txt"),
         "--targets", str(lmo_dir / "test_targets_bop19.json"), "--max-per-class", "1",
         "--threads", "1", "--pose", "direct", "--refine", "none", "--json", "-"],
        capture_output=True, text=True, check=True, timeout=300,
    )  # fmt: skip
    mean = json.loads(evaluated.stdout[evaluated.stdout.index("{") :])["mean"]
    assert rows["direct"]["add_s_01d"] == pytest.approx(100 * mean["add_s_01d"])
    assert rows["direct"]["recall"] == rows["fused"]["recall"]  # one detector, other poses
    assert all(r["ms"] > 0 for r in rows.values())
    assert (tmp_path / "pose_modes.md").read_text().count("\n| ") == 1 + len(rows)


def test_render_speed_times_the_whole_pipeline_and_its_stages(tmp_path, lmo_dir):
    run_script("render_speed.py", "--n", "2", "--workers", "1", "--scenes", "float",
               "--lmo", str(lmo_dir), "--out", str(tmp_path))  # fmt: skip
    record = json.loads((tmp_path / "render_speed.json").read_text())
    run = record["runs"]["float/1"]
    assert run["images_per_s"] == pytest.approx(2 / run["seconds"])
    assert run["cpu_s_per_image"] > 0
    assert set(record["stage_ms_one_process"]["float"]) == {
        "scene", "render", "masks", "composite", "write"
    }  # fmt: skip
    assert "--n 2 --workers 1 --scenes float" in (tmp_path / "render_speed.md").read_text()


def test_ablation_trains_each_row_from_the_config_and_scores_it_on_its_val_split(tmp_path):
    example = SCRIPTS.parent / "examples" / "lmo_synth"
    config = tmp_path / "tiny.yaml"
    config.write_text(
        "name: tiny\nnetwork: bislim\nsize: n\ninput_size: [96, 128]\n"
        "obj_ids: [1, 5, 6, 8, 9, 10, 11, 12]\n"
        f"data:\n  train:\n    - {{root: {example}, split: test}}\n"
        f"  val: {{root: {example}, split: test}}\n"
    )
    budget = ["--rows", "yolo6d", "--epochs", "1", "--epoch-size", "8"]
    folders = ["--runs", str(tmp_path / "runs"), "--out", str(tmp_path)]
    run_script("ablation.py", "--config", str(config), *budget, *folders)
    record = json.loads((tmp_path / "ablation.json").read_text())
    assert list(record["rows"]) == ["yolo6d"] and record["steps"] == 1
    report = json.loads((tmp_path / "runs" / "yolo6d" / "eval.json").read_text())
    assert report["frames"] == len(BopDataset(example, "test").frames)  # the val split, all of it
    assert record["rows"]["yolo6d"]["mean"] == report["mean"]
    info = subprocess.run([*CLI, "info", str(tmp_path / "runs" / "yolo6d" / "yolo6d.onnx")],
                          capture_output=True, text=True, check=True).stdout  # fmt: skip
    assert '"network": "yolo6d"' in info and '"loss": "yolo6d"' in info  # the row's overrides
    assert "`python benchmarks/ablation.py --config " in (tmp_path / "ablation.md").read_text()


def test_train_processes_trains_with_one_process_and_with_torchrun(tmp_path):
    run_script("train_processes.py", "--processes", "2", "--batch", "2", "--epoch-size", "4",
               "--input-size", "64x64", "--epochs", "2", "--out", str(tmp_path))  # fmt: skip
    record = json.loads((tmp_path / "train_processes.json").read_text())
    one, two = record["rows"]
    assert (one["processes"], two["processes"]) == (1, 2)
    assert (one["batch_per_process"], two["batch_per_process"]) == (2, 1)
    for row in (one, two):
        assert row["frames_per_second"] == pytest.approx(4 / row["epoch_seconds"])
    assert record["settings"]["epochs"] == 2 and "out" not in record["settings"]


def test_reality_check_renders_the_real_frames_silhouettes_as_bop_does(tmp_path, lmo_dir):
    run_script("reality_check.py", "--lmo", str(lmo_dir), "--images", "2",
               "--out", str(tmp_path / "overlays"), "--results", str(tmp_path))  # fmt: skip
    summary = json.loads((tmp_path / "reality_check.json").read_text())
    assert summary["images"] == 2 and summary["instances_inside_image"] > 0
    # the meshes at the ground-truth poses fill BOP's own boxes and pixel counts
    assert summary["bbox_corner_diff_px"]["max"] <= 1
    ratio = summary["px_count_all_ratio"]
    assert 0.98 <= ratio["min"] <= ratio["max"] <= 1.02
    assert len(list((tmp_path / "overlays").glob("*.png"))) == 2


def test_fake_quant_fidelity_compares_the_simulation_with_onnxruntime_int8(tmp_path, lmo_dir):
    import torch

    from bislim6d.export.checkpoint import save_checkpoint
    from bislim6d.export.config import load_config
    from bislim6d.export.nn.model import PoseNet

    config_path = tmp_path / "tiny.yaml"
    config_path.write_text(
        "name: tiny\nnetwork: bislim\nsize: n\ninput_size: [96, 128]\nobj_ids: [1]\n"
        f"data:\n  train: [{{root: {lmo_dir}, split: test}}]\n"  # the LM-O ape's mesh
    )
    config = load_config(config_path)
    torch.manual_seed(0)
    net = PoseNet(config.network_config()).eval()
    with torch.no_grad():  # convolutions that keep the signal's scale, so that outputs vary
        for module in net.modules():
            if isinstance(module, torch.nn.Conv2d):
                torch.nn.init.kaiming_normal_(module.weight, nonlinearity="relu")
    state = {"config": config.to_dict(), "model": net.state_dict(), "ema": net.state_dict()}
    checkpoint, model = tmp_path / "tiny.pt", tmp_path / "tiny.onnx"
    save_checkpoint({**state, "epoch": 0}, checkpoint)
    export = [*CLI, "export", str(checkpoint), "--out", str(model)]
    subprocess.run(export, check=True, capture_output=True, timeout=300)
    run_script("fake_quant_fidelity.py", str(checkpoint), str(model), "--name", "fq",
               "--out", str(tmp_path))  # fmt: skip
    rows = json.loads((tmp_path / "fq.json").read_text())["rows"]
    assert set(rows) == {"keypoints", "confidence"}
    for r in rows.values():
        assert r["int8_vs_fp32"] > 0 and r["simulated_vs_fp32"] > 0
        assert r["correlation"] > 0.1  # the simulation errs the way INT8 does
    assert (tmp_path / "fq.md").read_text().count("\n| ") == 3


def _eval_report(correct: list[tuple[bool, bool, bool]]) -> dict:
    """A `bislim6d eval --json` report of one object's instances, each (proj, ADD, 5cm5deg)."""
    names = ("proj_5px", "add_s_01d", "5cm5deg")
    rows = [
        {
            "scene_id": 2,
            "im_id": i,
            "obj_id": 1,
            "inst": 0,
            "correct": dict(zip(names, c, strict=True)),
        }
        for i, c in enumerate(correct)
    ]
    mean = {n: sum(c[j] for c in correct) / len(correct) for j, n in enumerate(names)}
    return {"mean": mean, "instances": rows}


def test_paired_counts_the_instances_one_model_alone_gets_right(tmp_path):
    """ADD(-S): 5 instances only B, 1 only A, 2 both: one-sided p = P(X >= 5 | 6 flips) =
    (6 + 1) / 64, two-sided twice that; 2D: no discordant instances, p 1."""
    a = [(True, False, False)] * 5 + [(True, True, False)] + [(True, True, True)] * 2
    b = [(True, True, False)] * 5 + [(True, False, False)] + [(True, True, True)] * 2
    paths = [tmp_path / "a.json", tmp_path / "b.json"]
    for path, report in zip(paths, (_eval_report(a), _eval_report(b)), strict=True):
        path.write_text(json.dumps(report))
    run_script("paired.py", *map(str, paths), "--out", str(tmp_path), "--name", "p")
    rows = {r["criterion"]: r for r in json.loads((tmp_path / "p.json").read_text())["rows"]}
    add = rows["add_s_01d"]
    assert (add["only_a"], add["only_b"]) == (1, 5)
    assert add["p_b_better"] == pytest.approx(7 / 64) and add["p_two_sided"] == pytest.approx(
        14 / 64
    )
    assert add["b"] - add["a"] == pytest.approx(100 * 4 / 8)
    assert rows["proj_5px"]["p_two_sided"] == 1.0 and rows["proj_5px"]["only_b"] == 0
    assert (
        "| add_s_01d | 37.5 | 87.5 | +50.0 | 1 | 5 | 0.109 | 0.219 |"
        in (tmp_path / "p.md").read_text()
    )
    paths[1].write_text(json.dumps(_eval_report(b[:-1])))
    command = [sys.executable, str(SCRIPTS / "paired.py"), *map(str, paths), "--out", str(tmp_path)]
    proc = subprocess.run(command, capture_output=True, text=True)
    assert proc.returncode != 0 and "different instances" in proc.stderr


def tiny_bislim_onnx(folder: Path) -> Path:
    """An untrained one-class bislim n exported at a 96x128 input into ``folder``."""
    import torch

    from bislim6d.export.nn.model import NetworkConfig, PoseNet
    from bislim6d.export.onnx_export import export_onnx
    from bislim6d.runtime.contract import ModelSpec

    torch.manual_seed(0)
    net = PoseNet(NetworkConfig("bislim", "n", 1)).eval()
    spec = ModelSpec(class_names=["ape"], obj_ids=[1], keypoints_3d=np.zeros((1, 9, 3)),
                     diameters=np.ones(1), symmetric=[False], input_size=(96, 128),
                     strides=list(net.strides))  # fmt: skip
    path = folder / "tiny.onnx"
    export_onnx(net, spec, path)
    return path


def test_int8_kernels_compares_each_weight_format_fused_and_exact(tmp_path, lmo_dir):
    fp32 = tiny_bislim_onnx(tmp_path)
    options = ["--weights", "s8", "u8", "--threads", "1", "--calib-count", "2", "--no-score"]
    run_script(
        "int8_kernels.py", "--fp32", str(fp32), *options, "--name", "k", "--out", str(tmp_path)
    )
    record = json.loads((tmp_path / "k.json").read_text())
    assert [r["weights"] for r in record["rows"]] == ["s8", "u8"]
    assert all(0 <= r["max_raw_difference"] < 1e3 for r in record["rows"])
    assert "fused" not in record["rows"][0]  # --no-score: raw differences only
    assert (tmp_path / "k.md").read_text().count("\n| ") == 3


def test_int8_calibration_scores_fp32_and_each_method_on_the_selection_sets(tmp_path, lmo_dir):
    fp32 = tiny_bislim_onnx(tmp_path)
    options = ["--methods", "minmax", "--threads", "1", "--calib-count", "2"]
    run_script("int8_calibration.py", str(fp32), *options, "--name", "c", "--out", str(tmp_path))
    record = json.loads((tmp_path / "c.json").read_text())
    assert [r["model"] for r in record["rows"]] == ["fp32", "INT8, minmax"]
    rates = [r["train_blocks"]["add_s_01d"] for r in record["rows"]]
    assert all(0 <= rate <= 100 for rate in rates)
    report = (tmp_path / "c.md").read_text()
    assert "--calib-count 2 --name c`: calibrated on 2 of the real train_blocks frames" in report


def test_int8_variants_times_each_variant_against_the_nano_fp32(tmp_path, lmo_dir):
    options = ["--threads", "1", "--rounds", "1", "--calib-count", "2", "--out", str(tmp_path)]
    run_script("int8_variants.py", *options)
    rows = json.loads((tmp_path / "int8_variants.json").read_text())["rows"]
    assert [r["variant"] for r in rows][0] == "fp32" and len(rows) == 4
    assert rows[0]["speedup"] == 1.0 and rows[0]["max_keypoint_logit_diff"] == 0.0
    assert all(r["network_ms"] > 0 and r["max_keypoint_logit_diff"] < 1e3 for r in rows)


def test_openvino_gather_compares_openvino_with_torch_on_small_graphs():
    pytest.importorskip("openvino")
    report = run_script("openvino_gather.py").stdout
    rows = [line for line in report.splitlines() if line.startswith("| ") and "---" not in line]
    differences = [float(line.split("|")[2]) for line in rows[1:]]
    assert len(differences) >= 2 and all(np.isfinite(differences))
