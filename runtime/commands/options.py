"""Options shared by the commands that run a model."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import click
import numpy as np

from ..estimator import TTA_SHIFTS
from ..pnp import PNP_METHODS

TTA_OPTION = click.option(
    "--tta/--no-tta", default=False, show_default=True,
    help=f"Test-time augmentation: fuse {len(TTA_SHIFTS)} passes over the image shifted by "
    f"{', '.join(map(str, TTA_SHIFTS))} (dx, dy) input px (about {len(TTA_SHIFTS)}x the "
    "inference time).",
)  # fmt: skip


def model_options(command: Callable) -> Callable:
    """--conf, --iou, --threads, --pnp, --refine, --max-det, --tta."""
    decorators = [
        click.option("--conf", default=0.25, show_default=True, type=click.FloatRange(0, 1),
                     help="Class-specific score threshold."),
        click.option("--iou", default=0.45, show_default=True, type=click.FloatRange(0, 1),
                     help="NMS IoU threshold on keypoint boxes."),
        click.option("--threads", type=click.IntRange(1), default=None,
                     help="onnxruntime threads [default: all cores]."),
        click.option("--pnp", "pnp_method", type=click.Choice(PNP_METHODS), default="sqpnp",
                     show_default=True, help="PnP solver."),
        click.option("--refine/--no-refine", default=False, show_default=True,
                     help="Refine poses with Levenberg-Marquardt (solvePnPRefineLM)."),
        click.option("--max-det", default=100, show_default=True, type=click.IntRange(1),
                     help="At most this many detections per image."),
        TTA_OPTION,
    ]  # fmt: skip
    for decorator in reversed(decorators):
        command = decorator(command)
    return command


def timing_summary(timings: list[dict[str, float]]) -> str:
    """``mean ms: preprocess a, inference b, ... ; X FPS`` over the given per-image timings."""
    if not timings:
        return "no images processed"
    stages = list(timings[0])
    means = {s: float(np.mean([t[s] for t in timings])) for s in stages}
    total = sum(means.values())
    parts = ", ".join(f"{s} {v:.2f}" for s, v in means.items())
    return f"mean ms per image: {parts} (total {total:.2f}, {1e3 / total:.1f} FPS)"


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
