"""Ablation in the spirit of BiSlim-6D tables 1-2, under one data set and one budget.

Rows (all from one config, default configs/ablation/lmo_scratch_table.yaml: the same
data, augmentation, input, optimiser and number of optimiser steps; only the network
and the loss change):

    yolo6d         Darknet-19 + passthrough, one stride-32 head, YOLO6D loss (baseline)
    csp-bifpn      CSPDarknet + BiFPN (dense convs), PLoss
    bislim-yolo6d  CSPDarknet + BiSlim-neck, YOLO6D loss
    bislim-ploss   CSPDarknet + BiSlim-neck, PLoss

Each row trains with ``bislim6d train``, exports with ``bislim6d export`` and is scored
with ``bislim6d eval`` on the config's validation split (for LM-O: the real val_blocks
frames, whole blocks apart from the train_blocks frames it trains on), with at most
``--max-per-class`` detections per object (LM-O holds one of each). Runs go to
``--runs`` (default benchmarks/runs/ablation, not committed); a finished row is not run
again. Results: benchmarks/results/ablation.*

    python benchmarks/ablation.py --epochs 4 --epoch-size 800 --threads 2
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from _common import BISLIM6D, REPO, add_results_option, write_results

from bislim6d.export.config import TrainConfig, load_config
from bislim6d.export.schema import ConfigError

CONFIG = REPO / "configs" / "ablation" / "lmo_scratch_table.yaml"
RUNS = REPO / "benchmarks" / "runs" / "ablation"
YOLO6D_LOSS = ["loss.kind=yolo6d", "loss.conf_warmup_epochs=1"]
ROWS = {
    "yolo6d": ("Darknet-19 (YOLO6D), YOLO6D loss", ["network=yolo6d", *YOLO6D_LOSS]),
    "csp-bifpn": ("CSPDarknet + BiFPN, PLoss", ["network=csp-bifpn"]),
    "bislim-yolo6d": ("CSPDarknet + BiSlim-neck, YOLO6D loss", YOLO6D_LOSS),
    "bislim-ploss": ("CSPDarknet + BiSlim-neck, PLoss", []),
}


def _run(args: list[str]) -> None:
    print("+ bislim6d", " ".join(args), flush=True)
    subprocess.run([BISLIM6D, *args], check=True, cwd=REPO)


def eval_arguments(config: TrainConfig, max_per_class: int) -> list[str]:
    """``bislim6d eval`` arguments after the model: the config's validation data, its
    BOP19 targets where the dataset has them, at most ``max_per_class`` per object."""
    val = config.data.val
    if val is None:
        raise ConfigError("the ablation's config needs data.val: the frames it scores on")
    arguments = [val.root]
    if val.split:
        arguments += ["--split", val.split]
    if val.split_file:
        arguments += ["--split-file", val.split_file]
    targets = Path(val.root) / f"{val.split or 'test'}_targets_bop19.json"
    if targets.is_file():
        arguments += ["--targets", str(targets)]
    return [*arguments, "--max-per-class", str(max_per_class)]


def train_and_eval(
    name: str, overrides: list[str], budget: list[str], config: Path, runs: Path, scoring: list[str]
) -> dict:
    run_dir = runs / name
    report_path = run_dir / "eval.json"
    if report_path.is_file():
        return json.loads(report_path.read_text())
    sets = [a for o in [*budget, *overrides, f"name={name}"] for a in ("--set", o)]
    start = time.time()
    resume = ["--resume"] if (run_dir / "last.pt").is_file() else []
    _run(["train", str(config), "--out", str(run_dir), "--no-val", *resume, *sets])
    train_seconds = time.time() - start
    _run(["export", str(run_dir / "last.pt"), "--force"])
    _run(["eval", str(run_dir / f"{name}.onnx"), *scoring, "--json", str(report_path)])
    report = json.loads(report_path.read_text())
    report["train_seconds"] = train_seconds
    report_path.write_text(json.dumps(report))
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=CONFIG)
    parser.add_argument("--epochs", type=int, default=6)
    parser.add_argument("--epoch-size", type=int, default=800)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--max-per-class", type=int, default=1)
    parser.add_argument("--rows", nargs="*", default=list(ROWS), choices=list(ROWS))
    parser.add_argument("--runs", type=Path, default=RUNS, help="folder of the training runs")
    add_results_option(parser)
    args = parser.parse_args()
    try:
        config = load_config(args.config)
        scoring = eval_arguments(config, args.max_per_class)
    except ConfigError as exc:
        sys.exit(f"error: {exc}")
    budget = [
        f"schedule.epochs={args.epochs}",
        f"schedule.epoch_size={args.epoch_size}",
        f"schedule.threads={args.threads}",
        "schedule.batch_size=8",
        "schedule.workers=0",
        f"schedule.warmup_epochs={min(3, max(1, args.epochs // 3))}",
    ]
    steps = args.epochs * (args.epoch_size // 8)
    results = {
        name: train_and_eval(name, ROWS[name][1], budget, args.config, args.runs, scoring)
        for name in args.rows
    }
    config_name = Path(os.path.relpath(args.config.resolve(), REPO))
    given = "" if args.config.resolve() == CONFIG else f" --config {config_name}"
    scored_on = Path(config.data.val.split_file or config.data.val.root).name
    lines = [
        f"# Ablation on {scored_on}, same data and budget for every row",
        "",
        f"Budget: {steps} optimiser steps of 8 images, {args.threads} thread(s); data, "
        f"input, augmentation and schedule of {config_name}; scored with at most "
        f"{args.max_per_class} detection(s) per object. Command: `python benchmarks/ablation.py"
        f"{given} --epochs {args.epochs} --epoch-size {args.epoch_size} --threads {args.threads}`",
        "",
        "| row | model | recall | 2D proj 5px | ADD(-S) 0.1d | 5cm5deg | train min |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, report in results.items():
        m = report["mean"]
        lines.append(
            f"| {name} | {ROWS[name][0]} | {100 * m['recall']:.1f} | {100 * m['proj_5px']:.1f} | "
            f"{100 * m['add_s_01d']:.1f} | {100 * m['5cm5deg']:.1f} | "
            f"{report.get('train_seconds', float('nan')) / 60:.1f} |"
        )
    summary = {
        k: {"mean": v["mean"], "train_seconds": v.get("train_seconds")} for k, v in results.items()
    }
    record = {"config": str(config_name), "steps": steps, "rows": summary}
    write_results("ablation", record, lines, args.out)


if __name__ == "__main__":
    main()
