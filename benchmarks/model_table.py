"""Parameters and GFLOPs of every network variant and size at several square input sizes.

Counts with ``bislim6d.export.nn.flops.count_flops`` (convolution FLOPs of one image,
2 per multiply-add; see that module for what is not counted) on untrained networks with
``--classes`` classes and one predictor per cell, and writes
``OUT/model_table.md`` and ``OUT/model_table.json``.

Usage: python benchmarks/model_table.py [--out benchmarks/results] [--sizes 320 416 640]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bislim6d.export.nn.flops import count_flops
from bislim6d.export.nn.model import NETWORKS, SIZES, NetworkConfig, PoseNet
from bislim6d.runtime.benchmark import machine_info
from bislim6d.runtime.results import write_text_atomic


def model_rows(input_sizes: list[int], num_classes: int) -> list[dict]:
    """One row per (network, size): params and, per input size, GFLOPs."""
    rows = []
    for network in NETWORKS:
        for size in SIZES:
            model = PoseNet(NetworkConfig(network, size, num_classes))
            counts = {s: count_flops(model, (s, s)) for s in input_sizes}
            first = counts[input_sizes[0]]
            rows.append(
                {
                    "network": network,
                    "size": size,
                    "params": first.params,
                    "gflops": {str(s): c.gflops for s, c in counts.items()},
                    "depthwise_gflops": {
                        str(s): c.depthwise_flops / 1e9 for s, c in counts.items()
                    },
                }
            )
    return rows


def markdown(rows: list[dict], input_sizes: list[int], num_classes: int) -> str:
    head = " | ".join(f"GFLOPs @{s}" for s in input_sizes)
    lines = [
        "# Parameters and GFLOPs of the model family",
        "",
        f"Untrained networks, {num_classes} classes, one predictor per cell, square inputs.",
        "GFLOPs: convolutions of one image, 2 FLOPs per multiply-add, biases included;",
        "batch norm (folded at export), activations, element-wise adds/fusions, pooling,",
        "upsampling, concat and shuffles are not counted (`export/nn/flops.py`).",
        "mfpn's vertical residuals are parameter-free adds, so it counts as csp-bifpn;",
        "yolo6d m is the original Darknet-19 width (n and s scale it by 1/3 and 2/3).",
        "magiccube and smo carry the 7 direct pose channels; magiccube's MagicCubeNet is a",
        "training loss, not in these counts; smo's attention products (query x key and the",
        "weighted sum of values) are matmuls, not convolutions, and are not counted.",
        "Reproduce: `python benchmarks/model_table.py`.",
        "",
        f"| network | size | params (M) | {head} |",
        "|---|---|---:|" + "---:|" * len(input_sizes),
    ]
    for row in rows:
        gflops = " | ".join(f"{row['gflops'][str(s)]:.2f}" for s in input_sizes)
        lines.append(f"| {row['network']} | {row['size']} | {row['params'] / 1e6:.2f} | {gflops} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    parser.add_argument("--sizes", type=int, nargs="+", default=[320, 416, 640])
    parser.add_argument("--classes", type=int, default=8)
    args = parser.parse_args(argv)
    rows = model_rows(args.sizes, args.classes)
    table = markdown(rows, args.sizes, args.classes)
    record = {"machine": machine_info(), "classes": args.classes, "rows": rows}
    write_text_atomic(args.out / "model_table.md", table)
    write_text_atomic(args.out / "model_table.json", json.dumps(record, indent=1))
    print(table)


if __name__ == "__main__":
    main()
