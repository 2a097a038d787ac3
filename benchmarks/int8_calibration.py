"""How much accuracy INT8 keeps with each calibration method, on the selection sets.

Quantises an fp32 bislim6d model as ``bislim6d export --int8 --calib-method M`` does
(calibrated on the 50 real LM-O ``splits/train_blocks.txt`` frames), once per method,
and scores the fp32 model and every INT8 file on the sets that choose settings, never on
val_blocks: the real train_blocks frames (which the calibration saw) and rendered
sequences (which nothing saw). At most one detection per class, the model's own pose
mode unless ``--pose``. Writes ``benchmarks/results/NAME.{md,json}`` (default int8_calibration).

Usage: python benchmarks/int8_calibration.py MODEL.onnx --sequence DIR [--sequence DIR]
       [--methods minmax percentile] [--keep-fp32 PREFIX ...] [--threads 2] [--pose fused]
       [--calib-count 50] [--name NAME] [--out DIR]

With ``--keep-fp32``, one more INT8 file: MinMax with the nodes of those name prefixes
left in fp32 (``export --int8-keep-fp32``).
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from _common import (
    REPO,
    add_results_option,
    calibration_folder,
    cpu_label,
    evaluated,
    selection_sources,
    write_results,
)

from bislim6d.export.quantize import CALIBRATION_METHODS, quantize_int8
from bislim6d.runtime.benchmark import machine_info
from bislim6d.runtime.estimator import PoseEstimator


def scores(model: Path, sets: list, args: argparse.Namespace) -> dict[str, dict[str, float]]:
    """Mean rates (%) of ``model`` on each selection set, by set name."""
    options = {"pose": args.pose} if args.pose else {}
    estimator = PoseEstimator(
        model, threads=args.threads, max_per_class=1, refine="none", **options
    )
    result = {}
    for name, dataset, targets in sets:
        report = evaluated(estimator, dataset, targets)
        result[name] = {k: 100 * v for k, v in report.mean.items()}
    return result


def markdown(rows: list[dict], args: argparse.Namespace, set_names: list[str]) -> list[str]:
    model = (
        os.path.relpath(args.model.resolve(), REPO)
        if args.model.resolve().is_relative_to(REPO)
        else args.model
    )
    sequences = "".join(f" --sequence {s}" for s in args.sequence)
    pose = f" --pose {args.pose}" if args.pose else ""
    name = f" --name {args.name}" if args.name != "int8_calibration" else ""
    count = f" --calib-count {args.calib_count}" if args.calib_count != 50 else ""
    kept = "".join(f" --keep-fp32 {p}" for p in args.keep_fp32)
    lines = [
        f"# INT8 calibration methods ({cpu_label()})",
        "",
        f"`python benchmarks/int8_calibration.py {model}{sequences} --methods "
        f"{' '.join(args.methods)}{kept} --threads {args.threads}{pose}{count}{name}`: "
        f"calibrated on {args.calib_count} of the real train_blocks frames; 2D projection "
        "5 px / ADD(-S) 0.1 d in percent, means over the objects, at most 1 detection per "
        "class. Selection sets only: val_blocks is not scored here.",
        "",
        "| model | " + " | ".join(set_names) + " |",
        "|---|" + "---:|" * len(set_names),
    ]
    for row in rows:
        cells = [f"{row[n]['proj_5px']:.1f} / {row[n]['add_s_01d']:.1f}" for n in set_names]
        lines.append(f"| {row['model']} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", type=Path)
    parser.add_argument("--sequence", type=Path, action="append", default=[])
    parser.add_argument("--methods", nargs="+", choices=list(CALIBRATION_METHODS))
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--pose", choices=["pnp", "direct", "fused"])
    parser.add_argument("--keep-fp32", action="append", default=[], metavar="PREFIX")
    parser.add_argument("--calib-count", type=int, default=50, help="calibration frames")
    parser.add_argument("--name", default="int8_calibration", help="results file name")
    add_results_option(parser)
    args = parser.parse_args()
    args.methods = args.methods or list(CALIBRATION_METHODS)
    sets = selection_sources(args.sequence)
    rows = [{"model": "fp32", **scores(args.model, sets, args)}]
    with tempfile.TemporaryDirectory() as tmp:
        calib = calibration_folder(Path(tmp), "train_blocks.txt")
        for method in args.methods:
            int8 = Path(tmp) / f"int8_{method}.onnx"
            quantize_int8(args.model, int8, calib, limit=args.calib_count, method=method)
            rows.append({"model": f"INT8, {method}", **scores(int8, sets, args)})
            print(rows[-1], flush=True)
        if args.keep_fp32:
            int8 = Path(tmp) / "int8_kept.onnx"
            quantize_int8(
                args.model, int8, calib, limit=args.calib_count, keep_fp32=tuple(args.keep_fp32)
            )
            label = "INT8, minmax, fp32: " + ", ".join(f"`{p}`" for p in args.keep_fp32)
            rows.append({"model": label, **scores(int8, sets, args)})
    settings = {
        **vars(args),
        "model": str(args.model),
        "sequence": [str(s) for s in args.sequence],
        "out": str(args.out),
    }
    data = {"settings": settings, "machine": machine_info(), "rows": rows}
    write_results(args.name, data, markdown(rows, args, [s[0] for s in sets]), args.out)


if __name__ == "__main__":
    main()
