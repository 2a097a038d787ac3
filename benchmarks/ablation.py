"""Ablation in the spirit of BiSlim-6D tables 1-2, under one data set and one budget.

Rows (all from configs/lmo_bislim_n.yaml: same data, augmentation, input 416x320,
optimiser and number of optimiser steps):

    yolo6d         Darknet-19 + passthrough, one stride-32 head, YOLO6D loss (baseline)
    csp-bifpn      CSPDarknet + BiFPN (dense convs), PLoss
    bislim-yolo6d  CSPDarknet + BiSlim-neck, YOLO6D loss
    bislim-ploss   CSPDarknet + BiSlim-neck, PLoss

Each row trains with ``bislim6d train``, exports with ``bislim6d export`` and is scored
with ``bislim6d eval`` on the real LM-O val split. Runs go to benchmarks/runs/ablation
(not committed); a finished row is not run again. Results: benchmarks/results/ablation.*

    python benchmarks/ablation.py --epochs 6 --epoch-size 800
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

from _common import REPO, SHARED, write_results

CONFIG = REPO / "configs" / "lmo_bislim_n.yaml"
RUNS = REPO / "benchmarks" / "runs" / "ablation"
YOLO6D_LOSS = ["loss.kind=yolo6d", "loss.conf_warmup_epochs=1"]
ROWS = {
    "yolo6d": ("Darknet-19 (YOLO6D), YOLO6D loss", ["network=yolo6d", *YOLO6D_LOSS]),
    "csp-bifpn": ("CSPDarknet + BiFPN, PLoss", ["network=csp-bifpn"]),
    "bislim-yolo6d": ("CSPDarknet + BiSlim-neck, YOLO6D loss", YOLO6D_LOSS),
    "bislim-ploss": ("CSPDarknet + BiSlim-neck, PLoss", []),
}


def _run(args: list[str]) -> None:
    print("+", " ".join(args), flush=True)
    subprocess.run(args, check=True, cwd=REPO)


def train_and_eval(name: str, overrides: list[str], budget: list[str]) -> dict:
    run_dir = RUNS / name
    report_path = run_dir / "eval.json"
    if report_path.is_file():
        return json.loads(report_path.read_text())
    sets = [a for o in [*budget, *overrides, f"name={name}"] for a in ("--set", o)]
    start = time.time()
    resume = ["--resume"] if (run_dir / "last.pt").is_file() else []
    _run(["bislim6d", "train", str(CONFIG), "--out", str(run_dir), "--no-val", *resume, *sets])
    train_seconds = time.time() - start
    _run(["bislim6d", "export", str(run_dir / "last.pt"), "--force"])
    lmo = SHARED / "data" / "lmo"
    _run(
        [
            "bislim6d",
            "eval",
            str(run_dir / f"{name}.onnx"),
            str(lmo),
            "--split",
            "test",
            "--split-file",
            str(lmo / "splits" / "val.txt"),
            "--targets",
            str(lmo / "test_targets_bop19.json"),
            "--json",
            str(report_path),
        ]
    )
    report = json.loads(report_path.read_text())
    report["train_seconds"] = train_seconds
    report_path.write_text(json.dumps(report))
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=6)
    parser.add_argument("--epoch-size", type=int, default=800)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--rows", nargs="*", default=list(ROWS))
    args = parser.parse_args()
    if not (SHARED / "data" / "lmo").is_dir():
        sys.exit(f"LM-O data not found under {SHARED}")
    budget = [
        f"schedule.epochs={args.epochs}",
        f"schedule.epoch_size={args.epoch_size}",
        f"schedule.threads={args.threads}",
        "schedule.batch_size=8",
        "schedule.workers=0",
        f"schedule.warmup_epochs={min(3, max(1, args.epochs // 3))}",
    ]
    steps = args.epochs * (args.epoch_size // 8)
    results = {name: train_and_eval(name, ROWS[name][1], budget) for name in args.rows}
    lines = [
        "# Ablation on real LM-O val (50 images), same data and budget for every row",
        "",
        f"Budget: {steps} optimiser steps of 8 images (416x320), {args.threads} thread(s); "
        "data, augmentation and schedule of configs/lmo_bislim_n.yaml. "
        f"Command: `python benchmarks/ablation.py --epochs {args.epochs} "
        f"--epoch-size {args.epoch_size} --threads {args.threads}`",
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
    write_results("ablation", {"steps": steps, "rows": summary}, lines)


if __name__ == "__main__":
    main()
