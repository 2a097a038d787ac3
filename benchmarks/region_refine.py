"""Region refinement and tracking (issue 20): accuracy, cost per object, tracking speed.

For each MODEL (its contour sidecar MODEL.contours.npz beside it, from ``bislim6d
contours``):
1. LM-O ``val_blocks`` scored as ``bislim6d eval ... --split-file splits/val_blocks.txt
   --targets test_targets_bop19.json --max-per-class 1`` does, without and with
   ``--refine region``;
2. the refinement's cost: median ms per refined object and median end-to-end ms per frame
   on four val_blocks frames (640 x 480), with and without refinement;
3. with ``--sequence DIR`` (repeatable; a BOP dataset rendered by ``bislim6d synth
   --sequence``, every scene one sequence): ADD(-S) and the pipeline's frames per second
   (what ``eval`` reports: mean ms per frame of preprocess + inference + postprocess +
   pnp + refine) detecting on every frame, detecting and refining every frame, and tracking with
   ``--detect-every N``.
Rates in percent, means over the objects. ``--scales`` sets the refinement's steps (px
per segment, one Gauss-Newton step each), ``--keypoint-weight`` the weight of the
detections' keypoints, ``--histogram-prior`` the histograms' prior count and
``--histogram-refresh`` the steps before which they are taken afresh (defaults:
RegionSettings'; settings are chosen by ``region_selection.py``); ``--append`` keeps the
rows of other models or settings; ``--sequences-only`` skips 1 and 2, for models that
trained on val_blocks. Writes benchmarks/results/region_refine.{md,json}.

Usage: python benchmarks/region_refine.py MODEL [MODEL ...] [--sequence DIR ...]
    [--detect-every 10] [--threads 2] [--runs 50] [--scales 2,1,1,1,1]
    [--keypoint-weight 0] [--histogram-prior 0] [--histogram-refresh 3] [--append]
    [--sequences-only]
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
from _common import REPO, RESULTS, cpu_label, synth_command, val_blocks_scores, write_results
from pose_modes import timing_images

from bislim6d.runtime.bop import BopDataset
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.evaluation import evaluate
from bislim6d.runtime.image import read_image
from bislim6d.runtime.region import RegionSettings
from bislim6d.runtime.tracking import FOLLOW_SETTINGS, Tracker

#: The CPU of rows written before rows named theirs.
EARLIER_CPU = "not recorded (runs before 2026-12-18 17:00 UTC)"
#: What ``settings_label`` lists.
SETTINGS_HEADER = "steps px; keypoint weight; histogram prior; retaken before step"


def with_settings(estimator: PoseEstimator, settings: RegionSettings) -> PoseEstimator:
    """The estimator, its region refiner (if any) set to ``settings``."""
    if estimator.region_refiner is not None:
        estimator.region_refiner.settings = settings
    return estimator


def cost(model: Path, threads: int, runs: int, settings: RegionSettings) -> dict:
    """Median refine ms per posed object, and median end-to-end ms per frame without and
    with refinement, on the timing frames (10 warm-up passes)."""
    images = timing_images()
    result = {}
    for refine in ("none", "region"):
        estimator = PoseEstimator(model, threads=threads, max_per_class=1, refine=refine)
        with_settings(estimator, settings)
        totals, per_object = [], []
        for i in range(10 + runs):
            detections = estimator(images[i % len(images)])
            if i < 10:
                continue
            timings = estimator.last_timings
            totals.append(sum(timings.values()))
            if refine == "region":
                per_object.append(timings["refine"] / max(sum(d.pose_ok for d in detections), 1))
        result["ms_refined" if refine == "region" else "ms_plain"] = float(np.median(totals))
        if refine == "region":
            result["refine_ms_per_object"] = float(np.median(per_object))
    return result


SEQUENCE_MODES = ("detect", "detect + refine", "track")


def sequence_scores(
    model: Path,
    root: Path,
    threads: int,
    detect_every: int,
    settings: RegionSettings,
    follow: RegionSettings = FOLLOW_SETTINGS,
    modes: tuple[str, ...] = SEQUENCE_MODES,
) -> list[dict]:
    """ADD(-S), 2D and FPS on every sequence of ``root`` in each of ``modes``: detect,
    detect + refine, track (following with ``follow``; also the median ms of the
    followed frames). No warm-up: the FPS holds each estimator's first, slower
    inferences."""
    dataset = BopDataset(root)
    rows = []
    for mode in modes:
        refine = "none" if mode == "detect" else "region"
        estimator = PoseEstimator(model, threads=threads, max_per_class=1, refine=refine)
        with_settings(estimator, settings)
        trackers: dict[int, Tracker] = {}
        timings, followed = [], []

        def poses(frame, estimator=estimator, trackers=trackers, timings=timings,
                  followed=followed, mode=mode):  # fmt: skip
            if mode == "track" and frame.scene_id not in trackers:
                trackers[frame.scene_id] = Tracker(estimator, detect_every, follow)
            runner = trackers[frame.scene_id] if mode == "track" else estimator
            detections = runner(read_image(frame.rgb_path), camera=frame.K)
            timings.append(sum(runner.last_timings.values()))
            if mode == "track" and not runner.last_detected:
                followed.append(timings[-1])
            return detections

        report = evaluate(dataset, poses)
        label = f"track, detect every {detect_every}" if mode == "track" else mode
        rows.append(
            {"mode": label, **{k: 100 * v for k, v in report.mean.items()},
             "fps": 1e3 / float(np.mean(timings)), "frames": len(timings)}
            | ({"followed_ms": float(np.median(followed))} if followed else {})
        )  # fmt: skip
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", type=Path)
    parser.add_argument("--sequence", type=Path, action="append", default=[],
                        help="a BOP dataset of rendered sequences (repeatable)")  # fmt: skip
    parser.add_argument("--detect-every", type=int, default=10)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--scales", type=lambda v: tuple(map(float, v.split(","))),
                        default=RegionSettings().scales)  # fmt: skip
    parser.add_argument("--keypoint-weight", type=float,
                        default=RegionSettings().keypoint_weight)  # fmt: skip
    parser.add_argument("--histogram-prior", type=float,
                        default=RegionSettings().histogram_prior)  # fmt: skip
    parser.add_argument("--histogram-refresh", type=steps_list,
                        default=RegionSettings().histogram_refresh,
                        help="comma-separated steps; '' for none")  # fmt: skip
    parser.add_argument("--append", action="store_true", help="keep other rows")
    parser.add_argument("--sequences-only", action="store_true",
                        help="no val_blocks rows (for models trained on val_blocks)")  # fmt: skip
    args = parser.parse_args()
    names = [os.path.relpath(model.resolve(), REPO) for model in args.models]
    chosen = {name: getattr(args, name) for name in
              ("scales", "keypoint_weight", "histogram_prior", "histogram_refresh")}  # fmt: skip
    settings = replace(RegionSettings(), **chosen)
    # JSON-like keys (lists, not tuples), so that they compare with rows read back
    recorded = {k: list(v) if isinstance(v, tuple) else v for k, v in chosen.items()}
    keys = [{"model": name, "cpu": cpu_label(), **recorded} for name in names]
    rows, sequence_rows = earlier_rows(keys) if args.append else ([], [])
    for model, key in zip(args.models, keys, strict=True):
        if not args.sequences_only:
            rows += val_blocks_rows(model, key, args.threads, args.runs, settings)
        for root in args.sequence:
            rendered = {"sequence": str(root), "synth": synth_command(root)}
            for row in sequence_scores(model, root, args.threads, args.detect_every, settings):
                sequence_rows.append(key | rendered | row)
                print(sequence_rows[-1], flush=True)
    lines = report_lines(rows, sequence_rows, args)
    data = {"val_blocks": rows, "sequence": sequence_rows, "threads": args.threads}
    write_results("region_refine", data, lines)


def val_blocks_rows(
    model: Path, key: dict, threads: int, runs: int, settings: RegionSettings
) -> list[dict]:
    """The model's val_blocks rows (``key`` and its scores) without and with refinement,
    the second with its ``cost``."""
    rows = []
    for refine in ("none", "region"):
        estimator = PoseEstimator(model, threads=threads, max_per_class=1, refine=refine)
        scores = val_blocks_scores(with_settings(estimator, settings))
        rows.append(key | {"refine": refine} | scores)
        print(rows[-1], flush=True)
    rows[-1] |= cost(model, threads, runs, settings)
    return rows


def steps_list(text: str) -> tuple[int, ...]:
    """``3`` or ``1,3`` -> (3,) or (1, 3); '' -> ()."""
    return tuple(int(v) for v in text.split(",") if v.strip())


def histogram_settings(row: dict) -> tuple[float, list[int]]:
    """(prior count, refresh steps) of a row; rows written before these settings
    existed ran without either."""
    return row.get("histogram_prior", 0.0), row.get("histogram_refresh", [])


def row_cpu(row: dict) -> str:
    """The CPU a row ran on (``EARLIER_CPU`` for rows written before rows named it)."""
    return row.get("cpu", EARLIER_CPU)


def row_key(row: dict) -> tuple:
    """(model, CPU, scales, keypoint weight, prior count, refresh steps) of a row."""
    prior, refresh = histogram_settings(row)
    return row["model"], row_cpu(row), row["scales"], row["keypoint_weight"], prior, refresh


def earlier_rows(keys: list[dict]) -> tuple[list[dict], list[dict]]:
    """The rows of region_refine.json that are not of these models and settings."""
    path = RESULTS / "region_refine.json"
    if not path.is_file():
        return [], []
    data = json.loads(path.read_text())
    again = [row_key(key) for key in keys]
    rows, sequence_rows = (
        [r for r in data[part] if row_key(r) not in again] for part in ("val_blocks", "sequence")
    )
    return rows, sequence_rows


def steps(scales: list[float]) -> str:
    """``2, 1, 1`` for scales [2.0, 1.0, 1.0]."""
    return ", ".join(f"{v:g}" for v in scales)


def settings_label(row: dict) -> str:
    """``1, 1, 1; keypoints 0.1; prior 0.5; retake 3`` (steps, the keypoints' weight, the
    histograms' prior count and the steps before which they are taken afresh)."""
    prior, refresh = histogram_settings(row)
    retake = ", ".join(map(str, refresh)) or "none"
    return (
        f"{steps(row['scales'])}; keypoints {row['keypoint_weight']:g}; prior {prior:g}; "
        f"retake {retake}"
    )


def settings_flags(row: dict) -> str:
    """The command-line flags that give a row's settings."""
    prior, refresh = histogram_settings(row)
    return (
        f"--scales {','.join(f'{v:g}' for v in row['scales'])} --keypoint-weight "
        f"{row['keypoint_weight']:g} --histogram-prior {prior:g} --histogram-refresh "
        f"'{','.join(map(str, refresh))}'"
    )


def refine_label(row: dict) -> str:
    """``none`` or ``region (1, 1, 1, 1, 1; keypoints 0.1; prior 0.5; retake 3)``."""
    return "none" if row["refine"] == "none" else f"region ({settings_label(row)})"


def report_lines(rows: list[dict], sequence_rows: list[dict], args) -> list[str]:
    """The markdown tables of region_refine.md."""
    models = " ".join(dict.fromkeys(r["model"] for r in rows))
    # from the rows, so that appended runs keep the sequences of earlier ones
    roots = list(dict.fromkeys(r["sequence"] for r in sequence_rows))
    sequence = "".join(f" --sequence {root}" for root in roots)
    sequence += f" --detect-every {args.detect_every}" if roots else ""
    runs = sorted({settings_flags(r) for r in rows})
    sequences_only = [r for r in sequence_rows if r["model"] not in models.split()]
    sequences_only_lines = []
    if sequences_only:  # models run with --sequences-only, on their own sequences
        only_models = " ".join(dict.fromkeys(r["model"] for r in sequences_only))
        only_roots = "".join(
            f" --sequence {root}" for root in dict.fromkeys(r["sequence"] for r in sequences_only)
        )
        sequences_only_lines.append(
            f"Sequences only (models trained on val_blocks): `python benchmarks/region_refine.py "
            f"{only_models}{only_roots} --detect-every {args.detect_every} --threads "
            f"{args.threads} --sequences-only --append`."
        )
    lines = [
        "# Region refinement and tracking",
        "",
        "LM-O val_blocks: 50 real frames, 371 instances, BOP19 targets, `--max-per-class 1`, "
        "each model's default pose mode. Rates in percent, mean over the 8 objects.",
        f"ms: medians over {args.runs} runs on 4 val_blocks frames (640x480), "
        f"{args.threads} threads; refine ms per object: the refine stage over the posed "
        "objects of the frame.",
        f"Reproduce: `python benchmarks/region_refine.py {models}"
        f"{sequence} --threads {args.threads} SETTINGS [--append]`"
        f" for each SETTINGS of: `{'`; `'.join(runs)}`. Tracked frames follow with steps "
        f"{steps(list(FOLLOW_SETTINGS.scales))}, no keypoints (the network did not run) and "
        f"histogram prior {FOLLOW_SETTINGS.histogram_prior:g} whatever the settings are.",
        *sequences_only_lines,
        "",
        "CPU: each row's; the INT8 file computes differently on CPUs with and without VNNI, "
        "and every ms depends on the CPU.",
        "",
        f"| model | CPU | refine ({SETTINGS_HEADER}) | recall | 2D proj 5 px | ADD(-S) 0.1 d "
        "| 5cm5deg | median depth err % | median rot err deg | ms per frame "
        "| refine ms per object |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        ms = f"{r['ms_refined']:.1f} (plain {r['ms_plain']:.1f})" if "ms_refined" in r else ""
        per_object = f"{r['refine_ms_per_object']:.1f}" if "refine_ms_per_object" in r else ""
        lines.append(
            f"| `{r['model']}` | {row_cpu(r)} | {refine_label(r)} | "
            f"{r['recall']:.1f} | {r['proj_5px']:.1f} | "
            f"{r['add_s_01d']:.1f} | {r['5cm5deg']:.1f} | {r['median_depth_pct']:.1f} | "
            f"{r['median_rot_deg']:.1f} | {ms} | {per_object} |"
        )
    if sequence_rows:
        lines += [
            "",
            "## Tracking rendered sequences",
            "",
            "FPS: the pipeline's (mean ms per frame of preprocess, inference, postprocess, "
            "pnp and refine), image reading and scoring not included. The sequences were "
            "rendered with:",
            "",
            *(f"- `{command}`" for command in dict.fromkeys(r["synth"] for r in sequence_rows)),
            "",
            f"| sequence | model | CPU | mode | refine ({SETTINGS_HEADER}) | frames | recall "
            "| 2D proj 5 px | ADD(-S) 0.1 d | 5cm5deg | FPS |",
            "|---|---|---|---|---|---:|---:|---:|---:|---:|---:|",
        ]
        for r in sequence_rows:
            lines.append(
                f"| `{r['sequence']}` | `{r['model']}` | "
                f"{row_cpu(r)} | {r['mode']} | "
                f"{settings_label(r)} | {r['frames']} | "
                f"{r['recall']:.1f} | "
                f"{r['proj_5px']:.1f} | {r['add_s_01d']:.1f} | {r['5cm5deg']:.1f} | "
                f"{r['fps']:.1f} |"
            )
    return lines


if __name__ == "__main__":
    main()
