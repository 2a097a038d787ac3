"""How the region refinement's settings are chosen (issue 20), on selection sets only.

``val_blocks`` is never looked at here: settings are picked on these sets, then scored
once on val_blocks by ``region_refine.py``. For each MODEL (its contour sidecar beside
it), from the model's own detections (at most 1 per class), with no refinement, with
RegionSettings' defaults and with each SETTINGS:
- ``train_blocks``: the 50 real LM-O frames of splits/train_blocks.txt, BOP19 targets;
- ``perturbed``: the same detections, their poses moved by val-like errors (a rotation of
  N(0, 4) degrees about a random axis, depth x (1 + N(0, 0.025)), N(0, 3) mm sideways),
  mean over ``--draws`` draws (seeds 0, 1, ...); the keypoints stay the network's;
- each ``--sequence DIR``: a rendered BOP dataset (``bislim6d synth --sequence``), every
  frame scored on its own (no tracking).
SETTINGS: a JSON object of RegionSettings fields that differ from the defaults, e.g.
'{"histogram_prior": 0, "histogram_refresh": []}'. ADD(-S) 0.1 d and 5cm5deg in percent,
means over the objects; ms: mean refine time per posed object. Writes
benchmarks/results/region_selection.{md,json}.

Usage: python benchmarks/region_selection.py MODEL [MODEL ...] [--sequence DIR ...]
    [--draws 3] [--threads 2] [--frames N] [--out DIR] [--settings SETTINGS ...]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass, fields, replace
from pathlib import Path

import cv2
import numpy as np
from _common import (
    REPO,
    add_results_option,
    selection_sources,
    synth_command,
    write_results,
)

from bislim6d.runtime.bop import BopDataset
from bislim6d.runtime.detection import Detection
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.evaluation import evaluate
from bislim6d.runtime.image import read_image
from bislim6d.runtime.region import RegionRefiner, RegionSettings

ROTATION_SIGMA_DEG = 4.0
DEPTH_SIGMA = 0.025
SIDEWAYS_SIGMA_MM = 3.0


def parse_settings(text: str) -> dict:
    """A JSON object of RegionSettings fields (lists become tuples)."""
    overrides = json.loads(text)
    known = {f.name for f in fields(RegionSettings)}
    if not isinstance(overrides, dict) or not set(overrides) <= known:
        raise argparse.ArgumentTypeError(f"{text!r}: not an object of {sorted(known)}")
    return {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()}


def perturbed(detections: list[Detection], rng: np.random.Generator) -> list[Detection]:
    """The detections with their poses moved by val-like errors (module docstring)."""
    moved = []
    for detection in detections:
        if not detection.pose_ok:
            moved.append(detection)
            continue
        axis = rng.normal(size=3)
        angle = np.radians(rng.normal(0, ROTATION_SIGMA_DEG))
        R = cv2.Rodrigues(axis / np.linalg.norm(axis) * angle)[0] @ detection.R
        sideways = np.r_[rng.normal(0, SIDEWAYS_SIGMA_MM, 2), 0.0]
        t = detection.t * (1 + rng.normal(0, DEPTH_SIGMA)) + sideways
        moved.append(replace(detection, R=R, t=t))
    return moved


@dataclass
class SelectionSet:
    """Frames of one set: images and fixed starting detections, by (scene_id, im_id)."""

    name: str
    dataset: BopDataset
    targets: dict | None
    images: dict
    starts: dict

    def score(self, refiner: RegionRefiner | None) -> tuple[float, float, list]:
        """(ADD(-S) %, 5cm5deg %, refine ms per object) from the starts, refined or not."""
        per_object_ms = []

        def poses(frame):
            key = (frame.scene_id, frame.im_id)
            detections = self.starts[key]
            if refiner is None:
                return detections
            start = time.perf_counter()
            refined = refiner(self.images[key], frame.K, detections)
            per_object_ms.append(1e3 * (time.perf_counter() - start) / max(len(detections), 1))
            return refined

        report = evaluate(self.dataset, poses, targets=self.targets)
        return 100 * report.mean["add_s_01d"], 100 * report.mean["5cm5deg"], per_object_ms


def selection_sets(
    estimator: PoseEstimator, sequences: list[Path], draws: int, frames: int | None
) -> list[SelectionSet]:
    """train_blocks, its perturbed draws and the sequences (the first ``frames`` frames
    of each, None: all)."""
    sets = []
    for name, dataset, set_targets in selection_sources(sequences):
        images, starts = {}, {}
        dataset.frames = [
            f for f in dataset.frames if set_targets is None or (f.scene_id, f.im_id) in set_targets
        ][:frames]
        for frame in dataset.frames:
            key = (frame.scene_id, frame.im_id)
            images[key] = read_image(frame.rgb_path)
            starts[key] = estimator(images[key], camera=frame.K)
        sets.append(SelectionSet(name, dataset, set_targets, images, starts))
    base = sets[0]
    for draw in range(draws):
        rng = np.random.default_rng(draw)
        starts = {key: perturbed(base.starts[key], rng) for key in sorted(base.starts)}
        sets.insert(1 + draw, replace(base, name=f"perturbed {draw}", starts=starts))
    return sets


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", type=Path)
    parser.add_argument("--sequence", type=Path, action="append", default=[])
    parser.add_argument("--draws", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--frames", type=int, help="only the first N frames of each set")
    add_results_option(parser)
    parser.add_argument("--settings", type=parse_settings, nargs="*", default=[])
    args = parser.parse_args()
    rows = []
    for model in args.models:
        estimator = PoseEstimator(model, threads=args.threads, max_per_class=1, refine="region")
        refiner, estimator.region_refiner = estimator.region_refiner, None
        sets = selection_sets(estimator, args.sequence, args.draws, args.frames)
        for overrides in [None, {}, *args.settings]:
            if overrides is not None:
                refiner.settings = replace(RegionSettings(), **overrides)
            row = {"model": os.path.relpath(model.resolve(), REPO), "settings": overrides}
            times = []
            for selection in sets:
                add, cm_deg, ms = selection.score(refiner if overrides is not None else None)
                row[selection.name] = {"add_s_01d": add, "5cm5deg": cm_deg}
                times += ms
            row["refine_ms_per_object"] = float(np.mean(times)) if times else None
            rows.append(row)
            print(row, flush=True)
    data = {"rows": rows, "threads": args.threads, "frames": args.frames}
    write_results("region_selection", data, report_lines(rows, args), args.out)


def settings_label(overrides: dict | None) -> str:
    """``none``, ``defaults`` or the overrides as ``field=value`` pairs."""
    if overrides is None:
        return "none"
    return ", ".join(f"{k}={v}" for k, v in overrides.items()) or "defaults"


def report_lines(rows: list[dict], args) -> list[str]:
    """The markdown table of region_selection.md."""
    models = " ".join(dict.fromkeys(r["model"] for r in rows))
    sequences = "".join(f" --sequence {root}" for root in args.sequence)
    settings = " ".join(f"'{json.dumps(overrides)}'" for overrides in args.settings)
    names = [k for k in rows[0] if k not in ("model", "settings", "refine_ms_per_object")]
    shown = [n for n in names if not n.startswith("perturbed")]
    columns = shown[:1] + ["perturbed"] * (args.draws > 0) + shown[1:]
    defaults = RegionSettings()
    lines = [
        "# Choosing the region refinement's settings (selection sets, never val_blocks)",
        "",
        f"`python benchmarks/region_selection.py {models}{sequences} --draws {args.draws} "
        f"--threads {args.threads} --settings {settings}`",
        "",
        "ADD(-S) 0.1 d / 5cm5deg in percent, means over the objects, each model's own "
        "detections (at most 1 per class). `perturbed`: the train_blocks detections moved by "
        f"val-like errors (rotation N(0, {ROTATION_SIGMA_DEG:g}) deg, depth "
        f"N(0, {100 * DEPTH_SIGMA:g})%, sideways N(0, {SIDEWAYS_SIGMA_MM:g}) mm), mean of "
        f"{args.draws} draws. Defaults: histogram_prior={defaults.histogram_prior:g}, "
        f"histogram_refresh={defaults.histogram_refresh}, the rest as RegionSettings "
        "documents. ms: mean refine time per object over all sets.",
        "",
        *(f"- `{root}`: `{synth_command(root)}`" for root in args.sequence),
        "",
        "| model | settings | " + " | ".join(columns) + " | ms |",
        "|---|---|" + "---:|" * (len(columns) + 1),
    ]
    for r in rows:
        draws = [r[n] for n in names if n.startswith("perturbed")]
        cells = [r[shown[0]]]
        if draws:
            cells.append({m: float(np.mean([d[m] for d in draws])) for m in draws[0]})
        cells += [r[n] for n in shown[1:]]
        ms = f"{r['refine_ms_per_object']:.2f}" if r["refine_ms_per_object"] else ""
        lines.append(
            f"| `{r['model']}` | {settings_label(r['settings'])} | "
            + " | ".join(f"{c['add_s_01d']:.1f} / {c['5cm5deg']:.1f}" for c in cells)
            + f" | {ms} |"
        )
    return lines


if __name__ == "__main__":
    main()
