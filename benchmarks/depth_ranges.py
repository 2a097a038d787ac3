"""How far the objects are from the camera in each dataset: per object, the 5th, 50th and
95th percentiles of the ground truth's depth t_z (mm), to check that renders cover the
real frames' distances.

Each ``--set`` is ``ROOT:SPLIT`` or ``ROOT:SPLIT:SPLIT_FILE`` (a BOP dataset, as
``bislim6d eval`` reads it). Writes ``benchmarks/results/NAME.{md,json}`` (default
depth_ranges).

Usage: python benchmarks/depth_ranges.py --set ROOT:SPLIT[:SPLIT_FILE] [--set ...]
       [--name NAME] [--out DIR]
"""

from __future__ import annotations

import argparse

import numpy as np
from _common import add_results_option, write_results

from bislim6d.runtime.bop import BopDataset


def depths(dataset: BopDataset) -> dict[int, np.ndarray]:
    """obj_id -> (n,) mm, the depth of every annotated instance of it."""
    found: dict[int, list[float]] = {}
    for frame in dataset.frames:
        for gt in frame.gt:
            found.setdefault(gt.obj_id, []).append(float(gt.t[2]))
    return {obj: np.array(values) for obj, values in sorted(found.items())}


def dataset_of(text: str) -> BopDataset:
    """``ROOT:SPLIT[:SPLIT_FILE]`` -> the dataset."""
    root, split, *rest = text.split(":")
    return BopDataset(root, split, rest[0] if rest else None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--set", action="append", required=True)
    parser.add_argument("--name", default="depth_ranges")
    add_results_option(parser)
    args = parser.parse_args()
    rows = []
    for text in args.set:
        for obj, values in depths(dataset_of(text)).items():
            p5, p50, p95 = np.percentile(values, [5, 50, 95])
            rows.append({"set": text, "obj_id": obj, "n": len(values), "p5": p5, "median": p50,
                         "p95": p95})  # fmt: skip
    flags = "".join(f" --set {text}" for text in args.set)
    lines = [
        "# Object depth t_z per dataset (mm)",
        "",
        f"`python benchmarks/depth_ranges.py{flags}`: per object, the 5th, 50th and 95th "
        "percentiles of the ground-truth depth of every annotated instance.",
        "",
        "| set | obj | n | p5 | median | p95 |",
        "|---|---:|---:|---:|---:|---:|",
        *(
            f"| `{r['set']}` | {r['obj_id']} | {r['n']} | {r['p5']:.0f} | {r['median']:.0f} | "
            f"{r['p95']:.0f} |"
            for r in rows
        ),
    ]
    write_results(args.name, {"rows": rows}, lines, args.out)


if __name__ == "__main__":
    main()
