"""False detections against the confidence threshold, on scenes where only some of the
objects appear (issue 18's other-scene target: at most one false detection per frame).

For each model and each ``--conf`` threshold, every ``--set`` (a rendered LM-O dataset,
e.g. the cat alone on a table among distractors: ``bislim6d synth ... --objects 6
--objects-per-image 1-1``; every instance counted) and, with ``--train-blocks``, the real
train_blocks frames (BOP19 targets) are scored as ``bislim6d eval --conf C`` scores them:
recall, 2D projection 5 px and ADD(-S) 0.1 d (percent, means over the objects present)
and false detections per frame (detections beyond the frame's instances of their object:
absent objects and duplicates). Sets that choose a threshold, never val_blocks.
Writes ``benchmarks/results/NAME.{md,json}`` (default false_detections).

Usage: python benchmarks/false_detections.py MODEL [MODEL ...] --set DIR [--set DIR ...]
       [--train-blocks] [--conf 0.25 0.35 0.45 0.55] [--max-per-class N (0: none)] [--threads 2]
       [--name NAME] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from _common import (
    LMO,
    REPO,
    add_results_option,
    cpu_label,
    evaluated,
    selection_sources,
    synth_command,
    write_results,
)

from bislim6d.runtime.estimator import PoseEstimator

SCORES = ("recall", "proj_5px", "add_s_01d")


def sources(sets: list[Path], train_blocks: bool) -> list:
    """(name, dataset, targets) of each rendered set, then the real train_blocks frames."""
    real, *rendered = selection_sources(sets)
    return rendered + ([real] if train_blocks else [])


def scores(model: Path, conf: float, source, args) -> dict:
    """One row: the rates (percent) and false detections per frame of a model on a set."""
    name, dataset, targets = source
    estimator = PoseEstimator(
        model, conf=conf, threads=args.threads, max_per_class=args.max_per_class
    )
    report = evaluated(estimator, dataset, targets)
    return {
        "model": os.path.relpath(model.resolve(), REPO),
        "set": name,
        "conf": conf,
        "max_per_class": estimator.postprocessor.max_per_class,  # None: no limit
        **{k: 100 * report.mean[k] for k in SCORES},
        "false_per_frame": report.false_per_frame,
        "frames": report.frames,
        "false_detections": {str(obj): n for obj, n in report.false_detections.items()},  # total
    }


def report_lines(rows: list[dict], args) -> list[str]:
    """The markdown of NAME.md."""
    models = " ".join(dict.fromkeys(r["model"] for r in rows))
    flags = "".join(f" --set {root}" for root in args.set)
    flags += " --train-blocks" if args.train_blocks else ""
    flags += f" --conf {' '.join(f'{c:g}' for c in args.conf)}"
    flags += "" if args.max_per_class is None else f" --max-per-class {args.max_per_class}"
    lines = [
        f"# False detections against the confidence threshold ({cpu_label()})",
        "",
        f"`python benchmarks/false_detections.py {models}{flags} --threads {args.threads}`: "
        "recall, 2D projection 5 px and ADD(-S) 0.1 d in percent (means over the objects "
        "present), false detections per frame (absent objects and duplicates); per class: "
        "the most detections of one object kept per image (the model's unless "
        "`--max-per-class` is given; - for no limit). Sets:",
        "",
        *(f"- `{synth_command(root)}`" for root in args.set),
        *([f"- `{LMO.name}` train_blocks frames, BOP19 targets"] if args.train_blocks else []),
        "",
        "| model | set | conf | per class | recall | 2D proj 5 px | ADD(-S) | false / frame |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| `{r['model']}` | `{r['set']}` | {r['conf']:g} | {r['max_per_class'] or '-'} | "
            f"{r['recall']:.1f} | "
            f"{r['proj_5px']:.1f} | {r['add_s_01d']:.1f} | {r['false_per_frame']:.2f} |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", type=Path, nargs="+")
    parser.add_argument("--set", type=Path, action="append", default=[])
    parser.add_argument("--train-blocks", action="store_true")
    parser.add_argument("--conf", type=float, nargs="+", default=[0.25, 0.35, 0.45, 0.55])
    parser.add_argument("--max-per-class", type=int)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--name", default="false_detections")
    add_results_option(parser)
    args = parser.parse_args()
    if not args.set and not args.train_blocks:
        parser.error("give at least one --set DIR or --train-blocks")
    rows = []
    for model in args.models:
        for source in sources(args.set, args.train_blocks):
            for conf in args.conf:
                rows.append(scores(model, conf, source, args))
                print(rows[-1], flush=True)
    data = {"cpu": cpu_label(), "threads": args.threads, "rows": rows}
    write_results(args.name, data, report_lines(rows, args), args.out)


if __name__ == "__main__":
    main()
