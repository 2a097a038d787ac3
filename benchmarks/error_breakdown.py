"""Where a model's ADD(-S) failures come from: depth, rotation or neither.

Runs a model on real LM-O frames (a split file; ``val_blocks.txt`` by default) as
``bislim6d eval`` does (same matching, BOP19 targets) and, for every detected instance,
scores ADD(-S) at 0.1 d four times: as estimated, with the estimated translation moved
along its own viewing ray to the true depth (``t * z_gt / z_est``: image position kept,
depth corrected), with the true rotation, and with every depth of the object divided by
the median of its ``z_est / z_gt`` over these frames (what one depth scale per object,
known in advance, could do at best: is the depth error a bias or scatter?). Also reports
the quartiles of the depth ratio ``z_est / z_gt`` and the rotation error.
Writes ``benchmarks/results/NAME.{md,json}`` (NAME: error_breakdown by default).

Usage: python benchmarks/error_breakdown.py [MODEL] [--lmo DIR] [--split-file F] [--conf C]
    [--pose MODE] [--max-per-class N] [--threads N] [--frames N] [--name NAME]
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from _common import REPO, SHARED, add_results_option, write_results
from tqdm import tqdm

from bislim6d.runtime.bop import BopDataset, Frame
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.evaluation import (
    MetricPoints,
    counted_instances,
    frames_to_evaluate,
    match,
    read_targets,
)
from bislim6d.runtime.image import read_image
from bislim6d.runtime.metrics import add_s_error, rotation_error_deg
from bislim6d.runtime.postprocess import POSE_MODES

THRESHOLD = 0.1  # of the diameter
RATES = ["add", "add_true_depth", "add_true_rotation", "add_object_depth_scale"]


@dataclass(frozen=True)
class Posed:
    """One detected, posed, counted instance: its estimate and ground truth.

    R_est, R_gt: (3, 3); t_est, t_gt: (3,) mm; points: (N, 3) mm, the metric's model points.
    """

    obj_id: int
    R_est: np.ndarray
    t_est: np.ndarray
    R_gt: np.ndarray
    t_gt: np.ndarray
    points: np.ndarray
    symmetric: bool
    limit_mm: float

    @property
    def depth_ratio(self) -> float:
        """z_est / z_gt."""
        return float(self.t_est[2] / self.t_gt[2])

    def correct(self, R: np.ndarray, t: np.ndarray) -> bool:
        """ADD(-S) of the pose (R, t) against the ground truth within the limit."""
        return add_s_error(self.points, R, t, self.R_gt, self.t_gt, self.symmetric) <= self.limit_mm


def frame_instances(
    frame: Frame, estimator: PoseEstimator, dataset: BopDataset, points: MetricPoints, targets
) -> list[Posed]:
    """The detected, posed, counted instances of a frame (matched as ``bislim6d eval``)."""
    detections = estimator(read_image(frame.rgb_path), camera=frame.K)
    keypoints_3d = {o: m.keypoints for o, m in dataset.objects.items()}
    gts = counted_instances(frame, targets)
    posed = []
    for obj_id in sorted({g.obj_id for g in gts}):
        model = dataset.objects[obj_id]
        instances = [g for g in gts if g.obj_id == obj_id]
        dets = [d for d in detections if d.obj_id == obj_id]
        for gt, det in zip(instances, match(instances, dets, frame.K, keypoints_3d), strict=True):
            if det is not None and det.pose_ok:
                posed.append(
                    Posed(
                        obj_id,
                        det.R,
                        det.t,
                        gt.R,
                        gt.t,
                        points(obj_id),
                        model.symmetric,
                        THRESHOLD * model.diameter,
                    )
                )
    return posed


def rows_of(posed: list[Posed]) -> list[dict]:
    """One row per instance (see the module doc); the object scale is the median depth
    ratio of the object's instances in ``posed``."""
    scale = {
        o: float(np.median([p.depth_ratio for p in posed if p.obj_id == o]))
        for o in {p.obj_id for p in posed}
    }
    return [
        {
            "obj_id": p.obj_id,
            "depth_ratio": p.depth_ratio,
            "rot_deg": rotation_error_deg(p.R_est, p.R_gt),
            "add": p.correct(p.R_est, p.t_est),
            "add_true_depth": p.correct(p.R_est, p.t_est / p.depth_ratio),
            "add_true_rotation": p.correct(p.R_gt, p.t_est),
            "add_object_depth_scale": p.correct(p.R_est, p.t_est / scale[p.obj_id]),
        }
        for p in posed
    ]


def summarise(rows: list[dict]) -> dict:
    """Quartiles of the depth ratio, median rotation error, ADD(-S) rates (%), for a set
    of rows."""
    ratio = np.array([r["depth_ratio"] for r in rows])
    q1, median, q3 = np.percentile(ratio, [25, 50, 75])
    return {
        "n": len(rows),
        "depth_ratio_q1": float(q1),
        "depth_ratio_median": float(median),
        "depth_ratio_q3": float(q3),
        "abs_depth_error_median_pct": float(np.median(np.abs(ratio - 1.0)) * 100),
        "rot_deg_median": float(np.median([r["rot_deg"] for r in rows])),
        **{k: 100.0 * float(np.mean([r[k] for r in rows])) for k in RATES},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "model", nargs="?", type=Path, default=REPO / "models/bislim6d_lmo_lite0_dev100.onnx"
    )
    parser.add_argument("--lmo", type=Path, default=SHARED / "data" / "lmo")
    parser.add_argument(
        "--split-file", type=Path, help="frames to run on (default LMO/splits/val_blocks.txt)"
    )
    parser.add_argument("--conf", type=float, help="score threshold (default: the model's)")
    parser.add_argument("--pose", choices=POSE_MODES, help="pose mode (default: the model's)")
    parser.add_argument("--max-per-class", type=int, help="default: the model's")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--frames", type=int, help="Only the first FRAMES frames.")
    parser.add_argument("--name", default="error_breakdown", help="results file name")
    add_results_option(parser)
    args = parser.parse_args()
    args.split_file = args.split_file or args.lmo / "splits" / "val_blocks.txt"
    dataset = BopDataset(args.lmo, "test", args.split_file)
    targets = read_targets(args.lmo / "test_targets_bop19.json")
    estimator = PoseEstimator(
        args.model,
        conf=args.conf,
        max_per_class=args.max_per_class,
        pose=args.pose,
        threads=args.threads,
    )
    points = MetricPoints(dataset.root, dataset.objects)
    frames = frames_to_evaluate(dataset, targets)[: args.frames]
    posed = [
        instance
        for frame in tqdm(frames, desc="breakdown", unit="img")
        for instance in frame_instances(frame, estimator, dataset, points, targets)
    ]
    rows = rows_of(posed)
    names = dict(zip(estimator.spec.obj_ids, estimator.spec.class_names, strict=True))
    per_object = {
        names[o]: summarise([r for r in rows if r["obj_id"] == o])
        for o in sorted({r["obj_id"] for r in rows})
    }
    overall = summarise(rows)
    settings = {k: getattr(args, k) for k in ("conf", "pose", "max_per_class", "frames")}
    write_results(
        args.name,
        {
            "model": args.model.name,
            "split_file": args.split_file.name,
            **settings,
            "per_object": per_object,
            "all": overall,
        },
        _markdown(args, per_object, overall),
        args.out,
    )


def _markdown(args, per_object: dict, overall: dict) -> list[str]:
    lines = [
        f"# ADD(-S) error breakdown: `{args.model.name}` on real LM-O `{args.split_file.name}`",
        "",
        f"`python benchmarks/error_breakdown.py {' '.join(sys.argv[1:])}` (detected, posed "
        "instances only, pooled; so ADD here is over detections, not over all instances as "
        "in `bislim6d eval`). z ratio: z_est / z_gt, first quartile / median / third; "
        "object scale: every depth of the object divided by its median z ratio.",
        "",
        "| object | n | z ratio | median abs depth err % | median rot deg "
        "| ADD(-S) | with true depth | with true rotation | with object scale |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, s in [*per_object.items(), ("**all**", overall)]:
        lines.append(
            f"| {name} | {s['n']} | {s['depth_ratio_q1']:.3f} / {s['depth_ratio_median']:.3f}"
            f" / {s['depth_ratio_q3']:.3f} | {s['abs_depth_error_median_pct']:.1f} "
            f"| {s['rot_deg_median']:.1f} | {s['add']:.1f} | {s['add_true_depth']:.1f} "
            f"| {s['add_true_rotation']:.1f} | {s['add_object_depth_scale']:.1f} |"
        )
    return lines


if __name__ == "__main__":
    main()
