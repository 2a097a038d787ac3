"""Training throughput of one process against ``torchrun --nproc_per_node N`` on this machine.

Trains ``configs/smoke.yaml`` (the committed example scene) with the real CLI: one process
with the whole batch on all cores, then N processes (gloo, DDP) with 1/N of the batch and
1/N of the cores each, the same global batch and samples per epoch. Frames per second
are those of the last epoch in log.csv (the first one warms up), so data loading,
augmentation, forward, backward, gradient averaging and the optimiser step are all
counted. Writes ``benchmarks/results/train_processes.{md,json}``.

Usage: python benchmarks/train_processes.py [--processes 2] [--batch 8] [--epoch-size 64]
       [--input-size 480x640] [--epochs 3] [--out DIR]
"""

from __future__ import annotations

import argparse
import csv
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import REPO, add_results_option, write_results


def train_seconds(out: Path, processes: int, args: argparse.Namespace) -> float:
    """Wall seconds of the last epoch of one run with ``processes`` processes."""
    height, width = args.input_size.split("x")
    cores = os.cpu_count() or 1
    settings = {
        "input_size": f"[{height},{width}]",
        "schedule.epochs": args.epochs,
        "schedule.epoch_size": args.epoch_size,
        "schedule.batch_size": args.batch // processes,
        "schedule.threads": max(1, cores // processes),
    }
    bin_dir = Path(sys.executable).parent
    command = [str(bin_dir / "bislim6d"), "train", str(REPO / "configs" / "smoke.yaml")]
    command += ["--out", str(out), "--no-val"]
    command += [a for key, value in settings.items() for a in ("--set", f"{key}={value}")]
    if processes > 1:
        torchrun = [str(bin_dir / "torchrun"), "--nproc_per_node", str(processes)]
        command = [*torchrun, "--standalone", *command]
    subprocess.run(command, check=True, capture_output=True, text=True)
    with open(out / "log.csv", newline="") as f:
        return float(list(csv.DictReader(f))[-1]["seconds"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--batch", type=int, default=8, help="global batch (all processes)")
    parser.add_argument("--epoch-size", type=int, default=64)
    parser.add_argument("--input-size", default="480x640", help="HxW")
    parser.add_argument("--epochs", type=int, default=3)
    add_results_option(parser)
    args = parser.parse_args()
    rows = []
    work = Path(tempfile.mkdtemp(prefix="bislim6d_ddp_"))
    try:
        for processes in (1, args.processes):
            seconds = train_seconds(work / f"p{processes}", processes, args)
            rows.append(
                {
                    "processes": processes,
                    "batch_per_process": args.batch // processes,
                    "threads_per_process": max(1, (os.cpu_count() or 1) // processes),
                    "epoch_seconds": seconds,
                    "frames_per_second": args.epoch_size / seconds,
                }
            )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    lines = [
        f"# Training throughput: 1 process vs torchrun ({os.cpu_count()} cores)",
        "",
        f"`python benchmarks/train_processes.py --processes {args.processes} "
        f"--batch {args.batch} --epoch-size {args.epoch_size} --input-size {args.input_size} "
        f"--epochs {args.epochs}`: configs/smoke.yaml (bislim n, example scene), global "
        f"batch {args.batch}, last of {args.epochs} epochs of {args.epoch_size} frames, "
        "wall time with data loading.",
        "",
        "| processes | batch / process | threads / process | s / epoch | frames/s |",
        "|---:|---:|---:|---:|---:|",
    ]
    lines += [
        f"| {r['processes']} | {r['batch_per_process']} | {r['threads_per_process']} | "
        f"{r['epoch_seconds']:.1f} | {r['frames_per_second']:.2f} |"
        for r in rows
    ]
    settings = {key: value for key, value in vars(args).items() if key != "out"}
    write_results("train_processes", {"settings": settings, "rows": rows}, lines, args.out)


if __name__ == "__main__":
    main()
