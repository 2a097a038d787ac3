"""Pose modes of models with direct pose channels on real LM-O frames: pnp, direct, fused.

For each model and each pose mode it can run, scores ``val_blocks`` exactly as
``bislim6d eval ... --split-file splits/val_blocks.txt --targets test_targets_bop19.json
--max-per-class 1`` does, and times the whole pipeline (``bislim6d benchmark``'s
measurement) on four val_blocks frames at 640 x 480. Columns: recall, 2D projection 5 px,
ADD(-S) 0.1 d, 5cm5deg (means over the 8 objects), median depth error and rotation error
over the posed instances (pooled), and the median end-to-end ms.
Writes benchmarks/results/pose_modes.{md,json}.

Usage: python benchmarks/pose_modes.py MODEL [MODEL ...] [--threads 2] [--runs 100] [--append]
       [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from _common import LMO, REPO, add_results_option, score_val_blocks, write_results

from bislim6d.runtime.benchmark import benchmark_estimator
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.image import read_image
from bislim6d.runtime.model import load_model
from bislim6d.runtime.postprocess import POSE_MODES

TIMING_FRAMES = ("000002/000102", "000002/000107", "000002/000110", "000002/000115")


def timing_images() -> list:
    """The TIMING_FRAMES, BGR uint8 (640 x 480)."""
    images = []
    for frame in TIMING_FRAMES:
        scene, image = frame.split("/")
        images.append(read_image(LMO / "test" / scene / "rgb" / f"{image}.png"))
    return images


def timing(model: Path, pose: str, threads: int, runs: int) -> float:
    """Median end-to-end ms per 640 x 480 frame."""
    estimator = PoseEstimator(model, threads=threads, max_per_class=1, pose=pose, refine="none")
    result = benchmark_estimator(estimator, timing_images(), warmup=10, runs=runs)
    return result.stages["total"]["median"]


def model_key(model: Path) -> str:
    """How a model is named in the table: its path relative to the repository."""
    return os.path.relpath(model.resolve(), REPO)


def earlier_rows(models: list[Path], out: Path) -> list[dict]:
    """The rows of ``out``/pose_modes.json that are not of ``models`` (to be measured again)."""
    path = out / "pose_modes.json"
    if not path.is_file():
        return []
    again = {model_key(model) for model in models}
    return [row for row in json.loads(path.read_text())["rows"] if row["model"] not in again]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", type=Path)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--runs", type=int, default=100)
    parser.add_argument(
        "--append",
        action="store_true",
        help="keep the rows of other models from the existing pose_modes.json",
    )
    add_results_option(parser)
    args = parser.parse_args()
    rows = earlier_rows(args.models, args.out) if args.append else []
    for model in args.models:
        spec = load_model(model, threads=1)[1]
        modes = POSE_MODES if spec.direct_pose else ("pnp",)
        for pose in modes:
            row = {"model": model_key(model), "pose": pose}
            row |= score_val_blocks(model, args.threads, pose=pose, refine="none")
            row["ms"] = timing(model, pose, args.threads, args.runs)
            rows.append(row)
            print(row, flush=True)
    models = list(dict.fromkeys(row["model"] for row in rows))
    lines = [
        "# Pose modes on real LM-O val_blocks",
        "",
        "50 real frames in whole blocks apart from every training frame, 371 instances, "
        "BOP19 targets, `--max-per-class 1`, fp32, onnxruntime.",
        "Rates in percent, mean over the 8 objects; medians pooled over the posed instances;",
        f"ms: median end to end per 640x480 frame, {args.threads} threads, "
        f"{args.runs} runs over 4 val_blocks frames.",
        f"Reproduce: `python benchmarks/pose_modes.py {' '.join(models)}`.",
        "",
        "| model | pose | recall | 2D proj 5 px | ADD(-S) 0.1 d | 5cm5deg | median depth err % "
        "| median rot err deg | ms |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| `{r['model']}` | {r['pose']} | {r['recall']:.1f} | {r['proj_5px']:.1f} | "
            f"{r['add_s_01d']:.1f} | {r['5cm5deg']:.1f} | {r['median_depth_pct']:.1f} | "
            f"{r['median_rot_deg']:.1f} | {r['ms']:.1f} |"
        )
    write_results("pose_modes", {"rows": rows, "threads": args.threads}, lines, args.out)


if __name__ == "__main__":
    main()
