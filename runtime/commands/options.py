"""Options shared by the commands that run a model."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import click
import numpy as np

from .. import checks
from ..contract import DEFAULT_CONF, DEFAULT_IOU, DEFAULT_MAX_DETECTIONS
from ..errors import OptionError
from ..estimator import REFINEMENTS, TTA_SHIFTS, PoseEstimator
from ..model import BACKENDS, MAX_THREADS
from ..openvino_backend import DEFAULT_PRECISION, OPENVINO_PRECISIONS
from ..pnp import PNP_METHODS
from ..postprocess import DEFAULT_DIRECT_POSE, POSE_MODES

TTA_OPTION = click.option(
    "--tta/--no-tta", default=False, show_default=True,
    help=f"Test-time augmentation: fuse {len(TTA_SHIFTS)} passes over the image shifted by "
    f"{', '.join(map(str, TTA_SHIFTS))} (dx, dy) input px (about {len(TTA_SHIFTS)}x the "
    "inference time).",
)  # fmt: skip
THREADS_OPTION = click.option(
    "--threads", type=click.IntRange(1, MAX_THREADS), default=None,
    help="Inference threads [default: all cores].",
)  # fmt: skip
BACKEND_OPTION = click.option(
    "--backend", type=click.Choice(BACKENDS), default="onnxruntime", show_default=True,
    help='Inference engine (openvino: pip install "bislim6d[openvino]").',
)  # fmt: skip
POSE_OPTION = click.option(
    "--pose", type=click.Choice(POSE_MODES), default=None,
    help="Pose from: pnp (the keypoints), direct (the direct pose channels), fused (PnP "
    f"rotation, direct depth) [default: pnp; {DEFAULT_DIRECT_POSE} for models with direct "
    "channels].",
)  # fmt: skip
PRECISION_OPTION = click.option(
    "--precision", type=click.Choice(OPENVINO_PRECISIONS), default=DEFAULT_PRECISION,
    show_default=True,
    help="OpenVINO's inference precision; auto: OpenVINO's choice for this CPU (bf16 on "
    "CPUs with bf16 units, AMX or AVX512-BF16; f32 on others); onnxruntime ignores it.",
)  # fmt: skip
REFINE_OPTION = click.option(
    "--refine", type=click.Choice(REFINEMENTS), default=None,
    help="Refine each pose: lm (Levenberg-Marquardt on the keypoints, solvePnPRefineLM) or "
    "region (align the object's contour with the image; needs MODEL.contours.npz beside "
    "the model, made by `bislim6d contours`); none for the network's poses alone, the "
    "fastest [default: the model's refine (bislim6d info), else none].",
)  # fmt: skip
REFINE_STEPS_OPTION = click.option(
    "--refine-steps", type=click.IntRange(1), default=None, metavar="N",
    help="Steps of --refine region (and --track's detection frames): fewer are faster, "
    "less accurate (about 0.3 ms per object per step on an AVX2 EPYC) [default: 5].",
)  # fmt: skip
MAX_PER_CLASS_OPTION = click.option(
    "--max-per-class", type=click.IntRange(0), default=None, metavar="N",
    help="Keep at most N detections of each class per image, the best after NMS (1 for "
    "datasets with one instance per object, like LM-O); 0: no limit [default: the model's "
    "max_per_class (bislim6d info), else no limit].",
)  # fmt: skip


class Probability(click.ParamType):
    """A number from 0 to 1; NaN and infinities are refused (``checks.probability``)."""

    name = "FLOAT 0..1"

    def convert(self, value: object, param: click.Parameter | None, ctx: click.Context | None):
        try:
            return checks.probability("value", float(value))
        except (TypeError, ValueError, OptionError):
            self.fail(f"{value!r} is not a number from 0 to 1", param, ctx)


def model_options(command: Callable) -> Callable:
    """--conf, --iou, --threads, --pnp, --refine, --refine-steps, --max-det,
    --max-per-class, --tta, --backend, --precision, --pose."""
    decorators = [
        click.option("--conf", type=Probability(),
                     help="Class-specific score threshold [default: the model's conf_threshold "
                     f"(bislim6d info), else {DEFAULT_CONF}]."),
        click.option("--iou", default=DEFAULT_IOU, show_default=True, type=Probability(),
                     help="NMS IoU threshold on keypoint boxes."),
        THREADS_OPTION,
        click.option("--pnp", "pnp_method", type=click.Choice(PNP_METHODS), default="sqpnp",
                     show_default=True, help="PnP solver."),
        REFINE_OPTION,
        REFINE_STEPS_OPTION,
        click.option("--max-det", default=DEFAULT_MAX_DETECTIONS, show_default=True,
                     type=click.IntRange(1), help="At most this many detections per image."),
        MAX_PER_CLASS_OPTION,
        TTA_OPTION,
        BACKEND_OPTION,
        PRECISION_OPTION,
        POSE_OPTION,
    ]  # fmt: skip
    for decorator in reversed(decorators):
        command = decorator(command)
    return command


def track_options(command: Callable) -> Callable:
    """--track and --detect-every."""
    command = click.option(
        "--detect-every", default=10, show_default=True, type=click.IntRange(1), metavar="N",
        help="With --track: run the network on every N-th frame (and after a track is lost).",
    )(command)  # fmt: skip
    return click.option(
        "--track", is_flag=True,
        help="Follow the objects through the frames in order (a video, images in name order, "
        "a BOP scene): detect every --detect-every frames, refine from the last poses in "
        "between (implies --refine region); detections get a track_id.",
    )(command)  # fmt: skip


def refinement(track: bool, refine: str | None, steps: int | None) -> tuple[str | None, int | None]:
    """The estimator's refinement and its steps: --refine's (None: the model's), or
    "region" with --track (which refuses another --refine); --refine-steps, which only a
    region refinement takes (the estimator checks a model's own)."""
    if track:
        if refine not in (None, "region"):
            raise click.UsageError(f"--track follows objects by --refine region, not {refine}")
        refine = "region"
    if steps is not None and refine not in (None, "region"):
        raise click.UsageError("--refine-steps sets the steps of --refine region or --track")
    return refine, steps


def settings_note(
    estimator: PoseEstimator,
    given: float | None,
    given_per_class: int | None = None,
    given_refine: str | None = None,
) -> str:
    """``conf 0.45, the model's`` (or ``default``, or nothing more when ``--conf`` was
    given), then ``; at most 1 per class`` and ``; refine region`` where they applied (each
    with ``, the model's`` when it came from the model): the detection settings a run
    used, for its summary line."""
    note = f"conf {estimator.postprocessor.conf:g}"
    if given is None:
        note += ", default" if estimator.spec.conf_threshold is None else ", the model's"
    limit = estimator.postprocessor.max_per_class
    if limit is not None:
        note += f"; at most {limit} per class"
        note += ", the model's" if given_per_class is None else ""
    if estimator.refine != "none":
        note += f"; refine {estimator.refine}"
        note += ", the model's" if given_refine is None else ""
    return note


def timing_summary(timings: list[dict[str, float]]) -> str:
    """Mean ms per stage and the FPS of the pipeline alone over per-image timings.

    The stages are the estimator's (preprocess, inference, postprocess, pnp): reading
    images, writing outputs and scoring (eval) are not in the FPS.
    """
    if not timings:
        return "no images processed"
    stages = list(timings[0])
    means = {s: float(np.mean([t[s] for t in timings])) for s in stages}
    total = sum(means.values())
    parts = ", ".join(f"{s} {v:.2f}" for s, v in means.items())
    return (
        f"pipeline mean ms per image: {parts} (total {total:.2f}, {1e3 / total:.1f} FPS; "
        "image reading, writing and scoring not included)"
    )


def split_options(command: Callable) -> Callable:
    """--split and --split-file, selecting the frames of a BOP dataset."""
    command = click.option(
        "--split-file",
        type=click.Path(path_type=Path),
        help="File of SCENE/IMAGE_ID lines selecting the frames.",
    )(command)
    return click.option("--split", help="Split folder (test, val, ...) [default: the only one].")(
        command
    )  # fmt: skip


MODEL_ARGUMENT = click.argument("model", type=click.Path(path_type=Path))
