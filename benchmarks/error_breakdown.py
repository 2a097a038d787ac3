"""Where a model's ADD(-S) failures come from: depth, rotation or neither.

Runs a model on the real LM-O val split exactly as ``bislim6d eval`` does (same matching,
BOP19 targets, SQPnP) and, for every detected instance, scores ADD(-S) at 0.1 d three
times: as estimated, with the estimated translation moved along its own viewing ray to
the true depth (``t * z_gt / z_est``: image position kept, depth corrected), and with the
true rotation. Also reports the depth ratio ``z_est / z_gt`` and the rotation error.
Writes ``benchmarks/results/error_breakdown.{md,json}``.

Usage: python benchmarks/error_breakdown.py [MODEL] [--lmo DIR] [--conf 0.25] [--frames N]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import REPO, SHARED, add_results_option, write_results
from tqdm import tqdm

from bislim6d.runtime.bop import BopDataset, Frame
from bislim6d.runtime.contract import DEFAULT_CONF
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.evaluation import MetricPoints, counted_instances, match, read_targets
from bislim6d.runtime.image import read_image
from bislim6d.runtime.metrics import add_s_error, rotation_error_deg

THRESHOLD = 0.1  # of the diameter
COLUMNS = ["depth_ratio", "rot_deg", "add", "add_true_depth", "add_true_rotation"]


def frame_rows(
    frame: Frame, estimator: PoseEstimator, dataset: BopDataset, points: MetricPoints, targets
) -> list[dict]:
    """One row per detected, posed, counted instance of a frame (see module doc)."""
    detections = estimator(read_image(frame.rgb_path), camera=frame.K)
    keypoints_3d = {o: m.keypoints for o, m in dataset.objects.items()}
    gts = counted_instances(frame, targets)
    rows = []
    for obj_id in sorted({g.obj_id for g in gts}):
        model = dataset.objects[obj_id]
        instances = [g for g in gts if g.obj_id == obj_id]
        dets = [d for d in detections if d.obj_id == obj_id]
        for gt, det in zip(instances, match(instances, dets, frame.K, keypoints_3d), strict=True):
            if det is None or not det.pose_ok:
                continue
            limit = THRESHOLD * model.diameter
            pts, sym = points(obj_id), model.symmetric
            t_true_depth = det.t * (gt.t[2] / det.t[2])
            rows.append(
                {
                    "obj_id": obj_id,
                    "depth_ratio": float(det.t[2] / gt.t[2]),
                    "rot_deg": rotation_error_deg(det.R, gt.R),
                    "add": add_s_error(pts, det.R, det.t, gt.R, gt.t, sym) <= limit,
                    "add_true_depth": add_s_error(pts, det.R, t_true_depth, gt.R, gt.t, sym)
                    <= limit,
                    "add_true_rotation": add_s_error(pts, gt.R, det.t, gt.R, gt.t, sym) <= limit,
                }
            )
    return rows


def summarise(rows: list[dict]) -> dict:
    """Medians of depth ratio and rotation error, ADD(-S) rates (%), for a set of rows."""
    ratio = np.array([r["depth_ratio"] for r in rows])
    return {
        "n": len(rows),
        "depth_ratio_median": float(np.median(ratio)),
        "abs_depth_error_median_pct": float(np.median(np.abs(ratio - 1.0)) * 100),
        "rot_deg_median": float(np.median([r["rot_deg"] for r in rows])),
        **{k: 100.0 * float(np.mean([r[k] for r in rows])) for k in COLUMNS[2:]},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "model", nargs="?", type=Path, default=REPO / "models/bislim6d_lmo_lite0_dev100.onnx"
    )
    parser.add_argument("--lmo", type=Path, default=SHARED / "data" / "lmo")
    parser.add_argument("--conf", type=float, default=DEFAULT_CONF)
    parser.add_argument("--frames", type=int, help="Only the first FRAMES val frames.")
    add_results_option(parser)
    args = parser.parse_args()
    dataset = BopDataset(args.lmo, "test", args.lmo / "splits" / "val.txt")
    targets = read_targets(args.lmo / "test_targets_bop19.json")
    estimator = PoseEstimator(args.model, conf=args.conf)
    points = MetricPoints(dataset.root, dataset.objects)
    frames = [f for f in dataset.frames if (f.scene_id, f.im_id) in targets][: args.frames]
    rows = [
        row
        for frame in tqdm(frames, desc="breakdown", unit="img")
        for row in frame_rows(frame, estimator, dataset, points, targets)
    ]
    names = dict(zip(estimator.spec.obj_ids, estimator.spec.class_names, strict=True))
    per_object = {
        names[o]: summarise([r for r in rows if r["obj_id"] == o])
        for o in sorted({r["obj_id"] for r in rows})
    }
    overall = summarise(rows)
    write_results(
        "error_breakdown",
        {"model": args.model.name, "conf": args.conf, "per_object": per_object, "all": overall},
        _markdown(args, per_object, overall),
        args.out,
    )


def _markdown(args, per_object: dict, overall: dict) -> list[str]:
    lines = [
        f"# ADD(-S) error breakdown: `{args.model.name}` on real LM-O val",
        "",
        f"`python benchmarks/error_breakdown.py {_shown(args.model)}` (conf "
        f"{args.conf}; detected, posed instances only, pooled; so ADD here is over detections, "
        "not over all instances as in `bislim6d eval`).",
        "",
        "| object | n | median z_est/z_gt | median abs depth err % | median rot deg "
        "| ADD(-S) | with true depth | with true rotation |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, s in [*per_object.items(), ("**all**", overall)]:
        lines.append(
            f"| {name} | {s['n']} | {s['depth_ratio_median']:.3f} "
            f"| {s['abs_depth_error_median_pct']:.1f} | {s['rot_deg_median']:.1f} "
            f"| {s['add']:.1f} | {s['add_true_depth']:.1f} | {s['add_true_rotation']:.1f} |"
        )
    return lines


def _shown(path: Path) -> str:
    """The path relative to the repository when it is inside it."""
    path = path.resolve()
    return str(path.relative_to(REPO)) if path.is_relative_to(REPO) else str(path)


if __name__ == "__main__":
    main()
