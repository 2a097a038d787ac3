"""``bislim6d predict MODEL SOURCE``: poses for images, folders, globs or videos."""

from __future__ import annotations

import time
from pathlib import Path

import click
import cv2
import numpy as np

from ..camera import ImageCameras, load_camera
from ..detection import Detection
from ..display import one_line, shown
from ..errors import CameraError
from ..estimator import PoseEstimator
from ..outputs import (
    assign_frame_ids,
    next_run_dir,
    prepare_output_dir,
    refuse_overlap,
    remove_stale,
)
from ..signals import StopRequest, stop_on_signals
from ..sources import Source, SourceItem
from ..tracking import Tracker
from .console import (
    IMAGE_ERRORS,
    MAX_PIXELS_OPTION,
    count,
    echo_above,
    list_problems,
    progress,
)  # fmt: skip
from .options import (
    MODEL_ARGUMENT,
    model_options,
    refinement,
    settings_note,
    timing_summary,
    track_options,
)
from .predict_outputs import PredictOutputs


@click.command()
@MODEL_ARGUMENT
@click.argument("source")
@click.option(
    "--camera",
    type=click.Path(path_type=Path),
    help="Camera JSON: fx/fy/cx/cy, a 3x3 K, or a BOP camera.json.",
)
@click.option(
    "--recursive", "-r", is_flag=True, help="Descend into sub-folders of a folder SOURCE."
)
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    help="Output folder [default: runs/predict/exp, exp2, ...].",
)
@click.option("--exist-ok", is_flag=True, help="Allow writing into a non-empty --out folder.")
@click.option(
    "--save-images/--no-save-images",
    default=True,
    show_default=True,
    help="Write annotated images (or video).",
)
@click.option(
    "--verbose", "-v", is_flag=True, help="Print every detection's pose (t mm, rotation vector)."
)
@track_options
@MAX_PIXELS_OPTION
@model_options
def predict(model, source, camera, recursive, out, exist_ok, save_images, verbose, track,
            detect_every, max_pixels, conf, iou, threads, pnp_method, refine, refine_steps,
            max_det, max_per_class, tta, backend, precision, pose) -> None:  # fmt: skip
    """Estimate poses in SOURCE: an image, a folder, a quoted glob or a video.

    Writes annotated images, one JSON per image (json/NAME.EXT.json) and a BOP results
    CSV (scene_id,im_id,obj_id,score,R,t,time) into the output folder. Intrinsics come
    from --camera, else per image from a BOP scene_camera.json (SCENE/rgb/IMAGE.png),
    else from the model's default camera. Files of a folder that are not images are
    skipped; unreadable images are listed and the rest processed (exit code 1). Ctrl-C
    or SIGTERM stops after the current image, keeping everything finished.
    """
    refine, refine_steps = refinement(track, refine, refine_steps)
    inputs = Source(source, recursive, max_pixels)
    estimator = PoseEstimator(
        model, None, conf, iou, threads, pnp_method, refine, max_det, tta, max_per_class,
        backend, precision, pose, refine_steps,
    )  # fmt: skip
    cameras = ImageCameras(estimator.camera, load_camera(camera) if camera else None)
    if not cameras.available_for(inputs.files):
        raise CameraError(
            f"{model}: no camera intrinsics for {source}: the model has no default camera and "
            "the images are not in a BOP layout with scene_camera.json; pass --camera FILE"
        )
    frame_ids = {} if inputs.is_video else assign_frame_ids(inputs.files)
    folder = _output_folder(out, exist_ok, inputs, recursive)
    video = f"{Path(source).stem}.mp4" if inputs.is_video else None
    fps = inputs.frame_rate() if inputs.is_video else 30.0
    with stop_on_signals(f"everything finished is in {shown(folder)}") as stop:
        outputs = PredictOutputs(folder, estimator.spec, save_images, frame_ids, video, fps)
        poses = Tracker(estimator, detect_every) if track else estimator
        run = _Run(poses, cameras, outputs, verbose)
        run.loop(inputs, stop)
        run.report(folder, inputs.skipped, settings_note(estimator, conf, max_per_class, refine))
    if run.failures:
        raise SystemExit(1)


def _output_folder(out: Path | None, exist_ok: bool, inputs: Source, recursive: bool) -> Path:
    """The run folder, made and checked before any work: apart from the inputs, empty
    unless ``exist_ok``, writable; an earlier run's results there are removed."""
    folder = next_run_dir(Path("runs/predict")) if out is None else out
    inside_ok = inputs.single or not (recursive or exist_ok)
    refuse_overlap(folder, inputs.root, inside_ok)
    folder = prepare_output_dir(folder, exist_ok)
    removed = remove_stale(folder) if exist_ok else 0
    if removed:
        click.echo(
            f"--exist-ok: removed {count(removed, 'result file')} of an earlier run from "
            f"{shown(folder)} (JSON documents, results_bop.csv); its other files are kept",
            err=True,
        )
    return folder


def pose_lines(name: str, detections: list[Detection]) -> list[str]:
    """One readable line per detection: name, score, t (mm) and rotation vector (deg)."""
    lines = []
    for d in detections:
        if not d.pose_ok:
            lines.append(f"{name}  {d.name} (obj {d.obj_id})  score {d.score:.2f}  no pose")
            continue
        rotvec = np.degrees(cv2.Rodrigues(np.asarray(d.R, np.float64))[0].ravel())
        t = ", ".join(f"{v:.1f}" for v in d.t)
        r = ", ".join(f"{v:.1f}" for v in rotvec)
        lines.append(
            f"{name}  {d.name} (obj {d.obj_id})  score {d.score:.2f}  t [{t}] mm  rot [{r}] deg"
        )
    return lines


class _Run:
    """One predict run: per image, camera, estimator (or tracker) and outputs; timings and
    failures."""

    def __init__(
        self,
        estimator: PoseEstimator | Tracker,
        cameras: ImageCameras,
        outputs: PredictOutputs,
        verbose: bool,
    ) -> None:
        self.estimator, self.cameras, self.outputs = estimator, cameras, outputs
        self.verbose = verbose
        self.timings: list[dict[str, float]] = []
        self.failures: list[str] = []
        self.detections = 0

    def loop(self, inputs: Source, stop: StopRequest) -> None:
        """Process every input until done or a stop is requested; close the outputs."""
        try:
            with progress(inputs, "predict", len(inputs)) as bar:
                for item in bar:
                    if stop.requested:
                        break
                    self.process(item)
        except BaseException:
            self.outputs.close_quietly()
            raise
        self.outputs.close()

    def _camera(self, item: SourceItem) -> np.ndarray | None:
        """The image's intrinsics, or None with the reason added to the failures."""
        try:
            K = self.cameras(item.path)
        except CameraError as exc:
            self.failures.append(str(exc))
            return None
        if K is None:
            self.failures.append(f"{shown(item.path)}: no camera intrinsics for this image")
        return K

    def process(self, item: SourceItem) -> None:
        """Estimate and write one image; a bad image is recorded as failed."""
        if item.error is not None:
            self.failures.append(item.error)
            return
        K = self._camera(item)
        if K is None:
            return
        start = time.perf_counter()
        try:
            detections = self.estimator(item.image, camera=K)
        except IMAGE_ERRORS as exc:
            self.failures.append(f"{shown(item.path)}: cannot process this image ({one_line(exc)})")
            return
        seconds = time.perf_counter() - start
        timings = self.estimator.last_timings
        if self.verbose:
            for line in pose_lines(shown(item.name), detections):
                echo_above(line)
        self.outputs.write(item, K, detections, seconds, timings)
        self.timings.append(timings)
        self.detections += len(detections)

    def report(self, folder: Path, skipped: list[str], threshold: str) -> None:
        """The summary line (``threshold``: ``settings_note``), where the results are, and
        the skipped and failed inputs."""
        click.echo(
            f"{count(len(self.timings), 'image')}, {count(self.detections, 'detection')}, "
            f"{len(self.failures)} failed, {len(skipped)} skipped ({threshold}); "
            f"{timing_summary(self.timings)}"
        )
        click.echo(f"Results in {shown(folder)}")
        list_problems("Skipped", skipped)
        list_problems("Failed", self.failures)
