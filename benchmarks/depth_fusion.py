"""Does fusing a detection's grid cells differently give a better depth?

The runtime's weighted NMS makes each detection's direct depth the score-weighted mean of
its cluster's log depths (the cells of its class whose keypoint box overlaps the best
one's at IoU >= the model's ``iou``). On real LM-O frames (a split file; train_blocks by
default: a selection set, never val_blocks) this compares that depth with the leader's
alone, the cluster's median, and the weighted mean and median of the cells down to a
lower score (``--low-conf``), each as the ratio z / z_gt of the keypoint-0 centre's depth.
One detection per class (LM-O holds one instance of each object). Writes
``benchmarks/results/NAME.{md,json}`` (default depth_fusion).

Usage: python benchmarks/depth_fusion.py MODEL [--split-file F] [--conf C] [--low-conf 0.1]
    [--threads 1] [--frames N] [--name NAME] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from _common import SHARED, add_results_option, write_results
from tqdm import tqdm

from bislim6d.runtime.bop import BopDataset, Frame
from bislim6d.runtime.decode import Candidates
from bislim6d.runtime.direct import DEPTH_CHANNEL, focal_length
from bislim6d.runtime.estimator import PoseEstimator
from bislim6d.runtime.evaluation import counted_instances, frames_to_evaluate, read_targets
from bislim6d.runtime.image import read_image
from bislim6d.runtime.nms import box_iou, keypoint_boxes

#: How each variant makes a log depth from the cluster's (log depths, scores) above each
#: threshold: ``high`` the cells scoring at least the model's threshold, ``low`` those
#: at least ``--low-conf``.
VARIANTS = {
    "score-weighted mean (the runtime)": lambda high, low: np.average(high[0], weights=high[1]),
    "leader alone": lambda high, low: high[0][np.argmax(high[1])],
    "median": lambda high, low: np.median(high[0]),
    "score-weighted mean down to --low-conf": lambda high, low: np.average(low[0], weights=low[1]),
    "median down to --low-conf": lambda high, low: np.median(low[0]),
}


def cluster(candidates: Candidates, class_id: int, leader_box: np.ndarray, iou: float):
    """(log depths (n,), scores (n,)) of the candidates of ``class_id`` whose keypoint box
    overlaps ``leader_box`` (4,) xyxy px at IoU >= ``iou``."""
    boxes = keypoint_boxes(candidates.keypoints)
    member = (candidates.class_ids == class_id) & (box_iou(leader_box[None], boxes)[0] >= iou)
    return candidates.direct[member, DEPTH_CHANNEL], candidates.scores[member]


def frame_ratios(
    frame: Frame, estimator: PoseEstimator, targets, low_conf: float
) -> list[list[float]]:
    """For each counted instance with a detection of its class: z / z_gt per variant."""
    post, spec = estimator.postprocessor, estimator.spec
    tensor, letterbox = estimator.preprocess(read_image(frame.rgb_path))
    raw = estimator.infer(tensor)
    high, low = post.candidates(raw, letterbox), post.candidates(raw, letterbox, low_conf)
    boxes = keypoint_boxes(high.keypoints)
    centres_mm = np.asarray(spec.keypoints_3d, np.float64)[:, 0]
    f = focal_length(frame.K)
    rows = []
    for gt in counted_instances(frame, targets):
        class_id = list(spec.obj_ids).index(gt.obj_id)
        mine = np.flatnonzero(high.class_ids == class_id)
        if not len(mine):
            continue
        # one detection per class: its NMS cluster leads with the class's best candidate
        leader_box = boxes[mine[np.argmax(high.scores[mine])]]
        members = [cluster(c, class_id, leader_box, post.iou) for c in (high, low)]
        z_gt = (gt.R @ centres_mm[class_id] + gt.t)[2]
        rows.append([float(np.exp(v(*members)) * f / z_gt) for v in VARIANTS.values()])
    return rows


def summary(ratios: np.ndarray) -> dict[str, float]:
    """Median and mean |z / z_gt - 1| (%), shares within 1 and 2% (%), of ratios (n,)."""
    error = 100.0 * np.abs(ratios - 1.0)
    return {
        "median_pct": float(np.median(error)),
        "mean_pct": float(np.mean(error)),
        "within_1pct": float(100.0 * np.mean(error < 1.0)),
        "within_2pct": float(100.0 * np.mean(error < 2.0)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", type=Path)
    parser.add_argument("--lmo", type=Path, default=SHARED / "data" / "lmo")
    parser.add_argument("--split-file", type=Path, help="default LMO/splits/train_blocks.txt")
    parser.add_argument("--conf", type=float, help="score threshold (default: the model's)")
    parser.add_argument("--low-conf", type=float, default=0.1)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--frames", type=int, help="only the first FRAMES frames")
    parser.add_argument("--name", default="depth_fusion", help="results file name")
    add_results_option(parser)
    args = parser.parse_args()
    split_file = args.split_file or args.lmo / "splits" / "train_blocks.txt"
    dataset = BopDataset(args.lmo, "test", split_file)
    targets = read_targets(args.lmo / "test_targets_bop19.json")
    estimator = PoseEstimator(args.model, conf=args.conf, threads=args.threads, refine="none")
    frames = frames_to_evaluate(dataset, targets)[: args.frames]
    rows = [
        row
        for frame in tqdm(frames, desc="depth fusion", unit="img")
        for row in frame_ratios(frame, estimator, targets, args.low_conf)
    ]
    ratios = np.array(rows).reshape(-1, len(VARIANTS))
    results = {name: summary(ratios[:, j]) for j, name in enumerate(VARIANTS)}
    record = {
        "model": args.model.name,
        "split_file": split_file.name,
        "conf": estimator.postprocessor.conf,
        "low_conf": args.low_conf,
        "instances": len(ratios),
        "variants": results,
    }
    write_results(args.name, record, _markdown(record), args.out)


def _markdown(record: dict) -> list[str]:
    lines = [
        f"# Depth of fused grid cells: `{record['model']}` on LM-O `{record['split_file']}`",
        "",
        f"`python benchmarks/depth_fusion.py {' '.join(sys.argv[1:])}`: {record['instances']} "
        f"detected instances, cells at score >= {record['conf']:g} (the cluster) or >= "
        f"{record['low_conf']:g} (down to --low-conf); |z / z_gt - 1| of the keypoint-0 "
        "centre, percent.",
        "",
        "| depth from | median | mean | within 1% | within 2% |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, s in record["variants"].items():
        lines.append(
            f"| {name} | {s['median_pct']:.2f} | {s['mean_pct']:.2f} "
            f"| {s['within_1pct']:.1f} | {s['within_2pct']:.1f} |"
        )
    return lines


if __name__ == "__main__":
    main()
