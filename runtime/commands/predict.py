"""``bislim6d predict MODEL SOURCE``: poses for images, folders, globs or videos."""

from __future__ import annotations

import time
from pathlib import Path

import click
import cv2
import numpy as np
from tqdm import tqdm

from ..camera import ImageCameras, load_camera
from ..detection import Detection
from ..draw import draw_detections
from ..errors import CameraError
from ..estimator import PoseEstimator
from ..results import (
    BOP_CSV_HEADER,
    VideoOutput,
    bop_csv_rows,
    frame_ids,
    image_json,
    prepare_output_dir,
    write_image_atomic,
    write_text_atomic,
)  # fmt: skip
from ..sources import Source, SourceItem
from .options import MODEL_ARGUMENT, model_options, timing_summary

_IMAGE_OUTPUT_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")


def _output_name(item: SourceItem) -> Path:
    """Relative output path (no suffix change) of an image: its name within the source."""
    name = Path(item.name)
    suffix = name.suffix.lower() if name.suffix.lower() in _IMAGE_OUTPUT_SUFFIXES else ".png"
    return name.with_suffix(suffix)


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
@model_options
def predict(model, source, camera, recursive, out, exist_ok, save_images, verbose, conf, iou,
            threads, pnp_method, refine, max_det, tta) -> None:  # fmt: skip
    """Estimate poses in SOURCE: an image, a folder, a quoted glob or a video.

    Writes annotated images, one JSON per image and a BOP results CSV
    (scene_id,im_id,obj_id,score,R,t,time) into the output folder. Intrinsics come from
    --camera, else per image from a BOP scene_camera.json (SCENE/rgb/IMAGE.png), else
    from the model's default camera.
    """
    inputs = Source(source, recursive)
    estimator = PoseEstimator(model, None, conf, iou, threads, pnp_method, refine, max_det, tta)
    cameras = ImageCameras(load_camera(camera) if camera else estimator.camera)
    if not cameras.available_for(inputs.files):
        raise CameraError(
            f"{model}: no camera intrinsics for {source}: the model has no default camera and "
            "the images are not in a BOP layout with scene_camera.json; pass --camera FILE"
        )
    run = _Run(estimator, prepare_output_dir(out, exist_ok), save_images, verbose)
    if inputs.is_video:
        run.video = VideoOutput(run.out_dir / f"{Path(source).stem}.mp4", inputs.frame_rate())
    for index, item in enumerate(tqdm(inputs, total=len(inputs), unit="img", desc="predict")):
        K = cameras(item.path) if item.error is None else None
        if item.error is None and K is None:
            item.error = f"{item.path}: no camera intrinsics for this image"
        run.process(index, item, K)
    run.finish()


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
    """State of one predict run: outputs written so far, timings, failures."""

    def __init__(
        self, estimator: PoseEstimator, out_dir: Path, save_images: bool, verbose: bool
    ) -> None:
        self.estimator, self.out_dir, self.save_images = estimator, out_dir, save_images
        self.verbose = verbose
        spans = np.ptp(estimator.spec.keypoints_3d[:, 1:], axis=1)  # (C, 3) box edge lengths
        self.axis_lengths = 0.5 * spans.min(axis=1)
        self.video: VideoOutput | None = None
        self.rows, self.timings, self.failures = [BOP_CSV_HEADER], [], []
        self.detections = 0

    def process(self, index: int, item: SourceItem, K: np.ndarray | None) -> None:
        if item.error is not None:
            self.failures.append(item.error)
            return
        start = time.perf_counter()
        detections = self.estimator(item.image, camera=K)
        seconds = time.perf_counter() - start
        if self.video is None:
            scene_id, im_id = frame_ids(item.path, index)
            name = _output_name(item)
        else:
            scene_id, im_id = 0, item.frame_index
            name = Path(f"{item.path.stem}_{item.frame_index:06d}.png")
        if self.verbose:
            for line in pose_lines(item.name, detections):
                tqdm.write(line)
        self.rows += bop_csv_rows(scene_id, im_id, detections, seconds)
        self.timings.append(self.estimator.last_timings)
        self.detections += len(detections)
        document = image_json(
            item.name, scene_id, im_id, K, detections, self.estimator.last_timings
        )
        write_text_atomic(self.out_dir / "json" / name.with_suffix(".json"), document)
        if self.save_images:
            annotated = draw_detections(item.image, detections, K, self.axis_lengths)
            if self.video is not None:
                self.video.write(annotated)
            else:
                write_image_atomic(self.out_dir / name, annotated)

    def finish(self) -> None:
        """Close outputs, print the summary, exit 1 listing the failures if there were any."""
        if self.video is not None:
            self.video.close()
        write_text_atomic(self.out_dir / "results_bop.csv", "\n".join(self.rows) + "\n")
        click.echo(
            f"{len(self.timings)} images, {self.detections} detections, "
            f"{len(self.failures)} failed; {timing_summary(self.timings)}"
        )
        click.echo(f"Results in {self.out_dir}")
        if self.failures:
            click.echo(f"{len(self.failures)} inputs failed:", err=True)
            for failure in self.failures:
                click.echo(f"  {failure}", err=True)
            raise SystemExit(1)
