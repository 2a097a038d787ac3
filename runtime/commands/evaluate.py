"""``bislim6d eval MODEL BOP_DIR``: accuracy on a BOP dataset."""

from __future__ import annotations

import json
from pathlib import Path

import click

from .. import evaluation
from ..bop import BopDataset, Frame
from ..detection import Detection
from ..display import one_line, shown
from ..errors import ImageReadError
from ..estimator import PoseEstimator
from ..image import read_image
from ..results import check_writable_file, write_text_atomic
from ..signals import stop_on_signals
from ..tracking import Tracker
from .console import IMAGE_ERRORS, MAX_PIXELS_OPTION, count, list_problems, progress
from .options import (
    MODEL_ARGUMENT,
    model_options,
    refinement,
    settings_note,
    split_options,
    timing_summary,
    track_options,
)


@click.command("eval")
@MODEL_ARGUMENT
@click.argument("bop_dir", type=click.Path(path_type=Path))
@split_options
@click.option(
    "--targets",
    type=click.Path(path_type=Path),
    help="BOP test targets JSON (e.g. test_targets_bop19.json): which instances count.",
)
@click.option(
    "--json",
    "json_path",
    type=click.Path(path_type=Path),
    help="Also write the full report (per instance) as JSON here ('-' for stdout: then "
    "stdout holds the JSON alone, the table goes to stderr).",
)
@track_options
@MAX_PIXELS_OPTION
@model_options
def evaluate(model, bop_dir, split, split_file, targets, json_path, track, detect_every,
             max_pixels, conf, iou, threads, pnp_method, refine, refine_steps, max_det,
             max_per_class, tta, backend, precision, pose) -> None:  # fmt: skip
    """Score MODEL on BOP_DIR: 2D projection 5 px, ADD(-S) 0.1 d, 5cm5deg, recall.

    Each image is processed with its own camera from scene_camera.json. Metrics use the
    meshes of BOP_DIR/models_eval when present, else BOP_DIR/models. Images that cannot
    be read are listed and scored as missed (exit code 1). With --track each scene is one
    sequence, its frames in image id order.
    """
    refine, refine_steps = refinement(track, refine, refine_steps)
    to_stdout = json_path is not None and str(json_path) == "-"
    if json_path is not None and not to_stdout:
        check_writable_file(json_path)  # fail now, not after the evaluation
    dataset = BopDataset(bop_dir, split, split_file)
    target_list = evaluation.read_targets(targets) if targets else None
    estimator = PoseEstimator(
        model, None, conf, iou, threads, pnp_method, refine, max_det, tta, max_per_class,
        backend, precision, pose, refine_steps,
    )  # fmt: skip
    trackers: dict[int, Tracker] = {}  # one per scene
    timings, failures = [], []

    def detect(frame: Frame) -> list[Detection]:
        stop.check()
        try:
            image = read_image(frame.rgb_path, max_pixels)
            if track and frame.scene_id not in trackers:
                trackers[frame.scene_id] = Tracker(estimator, detect_every)
            poses = trackers[frame.scene_id] if track else estimator
            detections = poses(image, camera=frame.K)
        except ImageReadError as exc:
            failures.append(str(exc))
            return []
        except IMAGE_ERRORS as exc:
            failures.append(f"{shown(frame.rgb_path)}: cannot process this image ({one_line(exc)})")
            return []
        timings.append(poses.last_timings)
        return detections

    frames = evaluation.frames_to_evaluate(dataset, target_list)
    names = dict(zip(estimator.spec.obj_ids, estimator.spec.class_names, strict=True))
    with stop_on_signals("nothing was written") as stop, progress(frames, "eval") as bar:
        report = evaluation.evaluate(dataset, detect, target_list, bar, names)
    click.echo(report.table(), err=to_stdout)
    click.echo(
        f"{count(len(frames), 'image')}, {count(report.pooled.instances, 'instance')} "
        f"({settings_note(estimator, conf, max_per_class, refine)}); {timing_summary(timings)}",
        err=to_stdout,
    )
    if to_stdout:
        click.echo(json.dumps(report.to_json(), indent=1))
    elif json_path is not None:
        write_text_atomic(json_path, json.dumps(report.to_json(), indent=1))
    list_problems("Could not be read, scored as missed", failures)
    if failures:
        raise SystemExit(1)
