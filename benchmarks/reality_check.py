"""Check the synth renderer against reality: LM-O meshes at ground-truth poses on real images.

For a few real LM-O test images, renders every annotated object with the image's K and
ground-truth pose, draws each rendered silhouette's outline over the photo (saved outside
the repository, default /work/data_synth/reality_check/), and compares the rendered full
silhouettes with the BOP annotations (``bbox_obj``, ``px_count_all`` in scene_gt_info.json,
which the BOP toolkit rendered independently from the same meshes and poses).
Writes ``benchmarks/results/reality_check.{md,json}``.

Usage: python benchmarks/reality_check.py [--images 6] [--out DIR] [--results DIR]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np
from _common import SHARED, add_results_option, write_results

from bislim6d.export.synth.annotate import instance_masks
from bislim6d.export.synth.objects import load_objects
from bislim6d.export.synth.renderer import DrawItem, Lighting, Renderer
from bislim6d.export.synth.scene import Placed
from bislim6d.runtime.bop import BopDataset
from bislim6d.runtime.keypoints import keypoints_from_vertices

LIGHT = Lighting(np.array([0.0, 0.0, -1.0]), np.full(3, 0.7), np.full(3, 0.3))
PALETTE = [(0, 255, 0), (255, 0, 255), (0, 255, 255), (255, 128, 0), (0, 128, 255), (255, 255, 0)]


def draw_outlines(image: np.ndarray, masks: list[np.ndarray]) -> np.ndarray:
    """BGR image with each mask's outline (1 px) drawn in its own colour."""
    out = image.copy()
    for i, mask in enumerate(masks):
        contours, _ = cv2.findContours(
            mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
        )
        cv2.drawContours(out, contours, -1, PALETTE[i % len(PALETTE)], 1)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lmo", type=Path, default=SHARED / "data" / "lmo")
    parser.add_argument("--scene", type=int, default=2)
    parser.add_argument("--images", type=int, default=6)
    parser.add_argument("--out", type=Path, default=Path("/work/data_synth/reality_check"),
                        help="folder of the overlay images")  # fmt: skip
    add_results_option(parser, "--results")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    data = BopDataset(args.lmo, split="test")
    frames = [f for f in data if f.scene_id == args.scene][: args.images]
    objects = {o.obj_id: o for o in load_objects(args.lmo / "models")}
    renderer = Renderer(640, 480)
    corners = {}
    for obj in objects.values():
        renderer.add_mesh(str(obj.obj_id), obj.mesh)
        corners[str(obj.obj_id)] = keypoints_from_vertices(obj.mesh.vertices)[1:]
    rows, render_ms = [], []
    for frame in frames:
        placed = []
        for label, gt in enumerate(frame.gt, 1):
            obj = objects[gt.obj_id]
            item = DrawItem(str(gt.obj_id), gt.R, gt.t, label)
            placed.append(Placed(item, gt.R @ obj.centre + gt.t, obj.radius, gt.obj_id))
        start = time.perf_counter()
        _, labels, coverage = renderer.render(frame.K, [p.item for p in placed], LIGHT)
        masks = instance_masks(renderer, frame.K, placed, labels, coverage, corners)
        render_ms.append(1000 * (time.perf_counter() - start))
        photo = cv2.imread(str(frame.rgb_path))
        name = f"{frame.scene_id:06d}_{frame.im_id:06d}.png"
        cv2.imwrite(str(args.out / name), draw_outlines(photo, [m.full for m in masks]))
        for gt, m in zip(frame.gt, masks, strict=True):
            ours = np.array(m.info["bbox_obj"], float)
            bop = np.asarray(gt.bbox_obj, float)
            inside = (
                ours[0] >= 0
                and ours[1] >= 0
                and ours[0] + ours[2] <= 640
                and ours[1] + ours[3] <= 480
            )
            rows.append(
                {
                    "image": name,
                    "obj_id": gt.obj_id,
                    "inside_image": bool(inside),
                    "bbox_obj_ours": ours.tolist(),
                    "bbox_obj_bop": bop.tolist(),
                    # ours - BOP for x_min, y_min, x_max, y_max
                    "corner_diff_px": (
                        np.r_[ours[:2], ours[:2] + ours[2:]] - np.r_[bop[:2], bop[:2] + bop[2:]]
                    ).tolist(),
                    "px_count_all_ours": m.info["px_count_all"],
                    "px_count_all_bop": _bop_info(frame, gt.inst)["px_count_all"],
                }
            )
    inside = [r for r in rows if r["inside_image"]]
    signed = np.array([r["corner_diff_px"] for r in inside])
    diffs = np.abs(signed)
    ratio = np.array([r["px_count_all_ours"] / r["px_count_all_bop"] for r in inside])
    summary = {
        "command": "python benchmarks/reality_check.py "
        + f"--images {args.images} --out {args.out}",
        "images": len(frames),
        "instances": len(rows),
        "instances_inside_image": len(inside),
        "bbox_corner_diff_px": {
            "mean": float(diffs.mean()),
            "max": float(diffs.max()),
            "share_within_1px": float((diffs <= 1).mean()),
            "signed_mean_xmin_ymin_xmax_ymax": signed.mean(axis=0).tolist(),
        },
        "px_count_all_ratio": {
            "mean": float(ratio.mean()),
            "min": float(ratio.min()),
            "max": float(ratio.max()),
        },
        "render_and_masks_ms_per_image": float(np.mean(render_ms[1:] or render_ms)),
        "overlays": str(args.out),
        "rows": rows,
    }
    lines = [
        "# synth renderer vs LM-O ground truth",
        "",
        f"Command: `{summary['command']}`",
        "",
        f"{len(frames)} real images of scene {args.scene}, {len(rows)} instances "
        f"({len(inside)} wholly inside the image). Rendered full-silhouette box vs BOP's "
        f"bbox_obj: mean corner difference {diffs.mean():.2f} px, max {diffs.max():.0f} px, "
        f"{100 * (diffs <= 1).mean():.0f}% of corners within 1 px; signed mean (ours - BOP) "
        f"x_min, y_min, x_max, y_max: {', '.join(f'{v:+.2f}' for v in signed.mean(axis=0))} px. "
        "px_count_all ours/BOP: "
        f"mean {ratio.mean():.3f} (min {ratio.min():.3f}, max {ratio.max():.3f}).",
        "",
        f"Render + masks: {summary['render_and_masks_ms_per_image']:.1f} ms per image. "
        f"Overlays (outlines of the rendered silhouettes on the photos): {args.out}",
    ]
    write_results("reality_check", summary, lines, args.results)


def _bop_info(frame, inst: int) -> dict:
    infos = json.loads((frame.scene_dir / "scene_gt_info.json").read_text())
    return infos[str(frame.im_id)][inst]


if __name__ == "__main__":
    main()
