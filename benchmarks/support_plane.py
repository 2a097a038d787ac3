"""Would a shared support plane fix depth? (table-top scenes: every object rests on it)

Depth is the shipped model's main error (models/README.md). In LM-O every object stands
on one table, so the objects of a frame constrain one another: fit the plane their
lowest points lie on and move each object along its viewing ray until its lowest point
is on it. This measures, before building it, (1) how well the ground-truth poses of a
split rest on one plane per frame (the residual of each object's lowest mesh point from
the frame's fitted plane, mm) and (2) how much such a correction would recover from
simulated depth scatter: each object's depth multiplied by exp(e), e normal with
standard deviation ``sigma`` of which a share ``rho`` (of the variance) is common to
the frame, rotations exact; the criterion is ADD(-S)'s 0.1 d on the translation alone.
The depths of a real network's detections are neither independent nor exact in
rotation, so (2) is an upper bound for what the plane adds.

Usage: python benchmarks/support_plane.py [--lmo DIR] [--split-file F] [--sigma 0.02 0.04 0.055]
    [--rho 0 0.5] [--draws 4] [--frames N] [--name NAME] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from _common import LMO, add_results_option, write_results

from bislim6d.runtime.bop import BopDataset, Frame

#: mm, Cauchy scale of the plane fit's residuals (objects off the plane count less).
ROBUST_MM = 10.0
#: mm, objects further than this from the fitted plane keep their depth.
GATE_MM = 60.0
#: Mesh points kept per object (evenly subsampled vertices).
POINTS_PER_OBJECT = 800


def lowest_points(objects: list[np.ndarray], up: np.ndarray) -> np.ndarray:
    """(N, 3) mm: the point of each object (points (P_i, 3) mm, camera frame) lowest
    along ``up`` (3,)."""
    return np.stack([points[np.argmin(points @ up)] for points in objects])


def fit_support_plane(objects: list[np.ndarray], iterations: int = 10) -> tuple[np.ndarray, float]:
    """The plane (unit ``up`` (3,) pointing towards the camera, offset d mm: up . x = d)
    that the objects' lowest points lie on, by reweighted least squares (Cauchy weights
    at ``ROBUST_MM``) from the plane of their centroids. objects: (P_i, 3) mm each, >= 3."""
    centroids = np.stack([points.mean(axis=0) for points in objects])
    up = np.linalg.svd(centroids - centroids.mean(axis=0))[2][2]
    up = up if up @ centroids.mean(axis=0) < 0 else -up
    weights = np.ones(len(objects))
    for _ in range(iterations):
        lowest = lowest_points(objects, up)
        centre = weights @ lowest / weights.sum()
        spread = (weights[:, None] * (lowest - centre)).T @ (lowest - centre)
        normal = np.linalg.eigh(spread)[1][:, 0]
        up = normal if normal @ up > 0 else -normal
        residual = (lowest - centre) @ up
        weights = 1.0 / (1.0 + (residual / ROBUST_MM) ** 2)
    return up, float(up @ centre)


def snapped(objects: list[np.ndarray], t: np.ndarray, up: np.ndarray, d: float) -> np.ndarray:
    """(N, 3) mm translations t (N, 3) moved along their rays so that each object's
    lowest point lies on the plane (up, d); objects more than ``GATE_MM`` off it keep t."""
    residual = lowest_points(objects, up) @ up - d
    scale = 1.0 - residual / (t @ up)  # t' = s t moves the lowest point by (s - 1) t
    return np.where((np.abs(residual) <= GATE_MM)[:, None], t * scale[:, None], t)


def _object_points(dataset: BopDataset) -> dict[int, np.ndarray]:
    """{obj_id: (P, 3) mm} evenly subsampled mesh vertices of each object, model frame."""
    points = {}
    for obj_id, model in dataset.objects.items():
        vertices = np.asarray(model.mesh.vertices, np.float64)
        points[obj_id] = vertices[:: max(1, len(vertices) // POINTS_PER_OBJECT)]
    return points


def _frames(dataset: BopDataset, limit: int | None) -> list[Frame]:
    """The frames with at least 3 annotated objects (a plane needs 3), the first ``limit``."""
    frames = [f for f in dataset.frames if len(f.gt) >= 3]
    return frames[:limit] if limit else frames


def plane_residuals(points: dict[int, np.ndarray], frames: list[Frame]) -> np.ndarray:
    """mm, every ground-truth object's lowest point off its frame's fitted plane."""
    residuals = []
    for frame in frames:
        objects = [points[g.obj_id] @ g.R.T + g.t for g in frame.gt]
        up, d = fit_support_plane(objects)
        residuals.append(lowest_points(objects, up) @ up - d)
    return np.concatenate(residuals)


def simulated(
    dataset: BopDataset,
    points: dict[int, np.ndarray],
    frames: list[Frame],
    sigma: float,
    rho: float,
    draws: int,
    rng: np.random.Generator,
) -> tuple[float, float]:
    """Percent of objects within 0.1 d on the translation, before and after snapping to
    the fitted plane, over ``draws`` simulated depth scatters of every frame."""
    before = after = count = 0
    for _ in range(draws):
        for frame in frames:
            n = len(frame.gt)
            e = sigma * (np.sqrt(rho) * rng.normal() + np.sqrt(1 - rho) * rng.normal(size=n))
            t_true = np.stack([g.t for g in frame.gt])
            t = t_true * np.exp(e)[:, None]
            objects = [points[g.obj_id] @ g.R.T + ti for g, ti in zip(frame.gt, t, strict=True)]
            t_plane = snapped(objects, t, *fit_support_plane(objects))
            tolerance = np.array([0.1 * dataset.objects[g.obj_id].diameter for g in frame.gt])
            before += np.sum(np.linalg.norm(t - t_true, axis=1) < tolerance)
            after += np.sum(np.linalg.norm(t_plane - t_true, axis=1) < tolerance)
            count += n
    return 100.0 * before / count, 100.0 * after / count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lmo", type=Path, default=LMO, help="the LM-O BOP folder")
    parser.add_argument("--split-file", type=Path, help="default: LMO/splits/train_blocks.txt")
    parser.add_argument("--sigma", type=float, nargs="+", default=[0.02, 0.04, 0.055])
    parser.add_argument("--rho", type=float, nargs="+", default=[0.0, 0.5])
    parser.add_argument("--draws", type=int, default=4)
    parser.add_argument("--frames", type=int, help="the first N frames of 3+ objects only")
    parser.add_argument("--name", default="support_plane")
    add_results_option(parser)
    args = parser.parse_args()
    command = " ".join(["python benchmarks/support_plane.py", *sys.argv[1:]])
    split_file = args.split_file or args.lmo / "splits" / "train_blocks.txt"
    dataset = BopDataset(args.lmo, "test", split_file)
    points, frames = _object_points(dataset), _frames(dataset, args.frames)
    residual = np.abs(plane_residuals(points, frames))
    rng = np.random.default_rng(0)
    rows = [
        {"sigma": s, "rho": r, **dict(zip(("before", "after"), simulated(
            dataset, points, frames, s, r, args.draws, rng), strict=True))}
        for s in args.sigma for r in args.rho
    ]  # fmt: skip
    stats = {q: float(np.percentile(residual, p)) for q, p in (("median", 50), ("p90", 90))}
    lines = [
        "# A shared support plane against depth scatter (simulation)",
        "",
        f"`{command}`: {len(frames)} frames of {split_file.name} with 3 or more objects, "
        f"{len(residual)} objects (ground truth), {args.draws} draws of each scatter.",
        "",
        f"Lowest mesh point off the frame's fitted plane: median {stats['median']:.1f} mm, "
        f"90th percentile {stats['p90']:.1f} mm, largest {residual.max():.1f} mm.",
        "",
        "| depth scatter sigma | share common to the frame | within 0.1 d | after the plane |",
        "|---:|---:|---:|---:|",
        *(
            f"| {r['sigma']:g} | {r['rho']:g} | {r['before']:.1f} | {r['after']:.1f} |"
            for r in rows
        ),
    ]
    data = {"frames": len(frames), "residual_mm": stats, "rows": rows}
    write_results(args.name, data, lines, args.out)


if __name__ == "__main__":
    main()
