"""Training step time with channels_last (NHWC) against contiguous (NCHW) activations.

Trains each given config with the real CLI (``bislim6d train CONFIG --no-val``) for a
few short epochs, once per ``schedule.memory_format``, in alternating rounds, and reads
the last epoch's wall seconds from log.csv (the first epoch warms up), so data loading,
augmentation, forward, backward and the optimiser step are all counted. Writes
``benchmarks/results/train_layout.{md,json}``.

Usage: python benchmarks/train_layout.py CONFIG [CONFIG ...] [--epochs 2]
       [--epoch-size 64] [--rounds 2] [--threads 2] [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import csv
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from _common import cpu_label, write_results

from bislim6d.export.config import MEMORY_FORMATS, load_config
from bislim6d.runtime.benchmark import machine_info


def epoch_seconds(config: Path, memory_format: str, out: Path, args: argparse.Namespace) -> float:
    """Wall seconds of the last epoch of one short run of ``config``."""
    settings = {
        "schedule.epochs": args.epochs,
        "schedule.epoch_size": args.epoch_size,
        "schedule.threads": args.threads,
        "schedule.memory_format": memory_format,
    }
    command = [str(Path(sys.executable).parent / "bislim6d"), "train", str(config)]
    command += ["--out", str(out), "--no-val"]
    command += [a for key, value in settings.items() for a in ("--set", f"{key}={value}")]
    command += [a for extra in args.set for a in ("--set", extra)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
    with open(out / "log.csv", newline="") as f:
        return float(list(csv.DictReader(f))[-1]["seconds"])


def timed_rows(args: argparse.Namespace, work: Path) -> list[dict]:
    """One row per (config, memory format): median last-epoch seconds over the rounds."""
    seconds: dict[tuple[str, str], list[float]] = {}
    for round_index in range(args.rounds):
        for config in args.configs:
            for memory_format in MEMORY_FORMATS:
                out = work / f"{config.stem}_{memory_format}_{round_index}"
                key = (str(config), memory_format)
                seconds.setdefault(key, []).append(epoch_seconds(config, memory_format, out, args))
                shutil.rmtree(out, ignore_errors=True)
    return [
        {
            "config": config,
            "memory_format": memory_format,
            "epoch_seconds": values,
            "median_epoch_seconds": statistics.median(values),
            "seconds_per_step": statistics.median(values) / steps_per_epoch(config, args),
        }
        for (config, memory_format), values in seconds.items()
    ]


def steps_per_epoch(config: str, args: argparse.Namespace) -> int:
    """Optimiser steps in one of the runs' epochs (--epoch-size over the batch size)."""
    return args.epoch_size // load_config(config, tuple(args.set)).schedule.batch_size


def markdown(rows: list[dict], args: argparse.Namespace) -> list[str]:
    extra = "".join(f" --set {s}" for s in args.set)
    configs = " ".join(str(c) for c in args.configs)
    lines = [
        f"# Training step time by memory layout ({cpu_label()}, {args.threads} threads)",
        "",
        f"`python benchmarks/train_layout.py {configs} --epochs {args.epochs} "
        f"--epoch-size {args.epoch_size} --rounds {args.rounds} --threads {args.threads}"
        f"{extra}`: `bislim6d train CONFIG --no-val`, wall seconds of the last of "
        f"{args.epochs} epochs of {args.epoch_size} samples (data loading included), "
        f"median of {args.rounds} alternating rounds.",
        "",
        "| config | memory format | s / epoch | s / step | vs contiguous |",
        "|---|---|---:|---:|---:|",
    ]
    contiguous = {
        r["config"]: r["median_epoch_seconds"] for r in rows if r["memory_format"] == "contiguous"
    }
    for r in rows:
        speedup = contiguous[r["config"]] / r["median_epoch_seconds"]
        lines.append(
            f"| `{r['config']}` | {r['memory_format']} | {r['median_epoch_seconds']:.1f} | "
            f"{r['seconds_per_step']:.2f} | {speedup:.2f}x |"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("configs", nargs="+", type=Path)
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--epoch-size", type=int, default=64)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--set", action="append", default=[], help="extra config override")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bislim6d_layout_"))
    try:
        rows = timed_rows(args, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    settings = {**vars(args), "configs": [str(c) for c in args.configs]}
    data = {"settings": settings, "machine": machine_info(), "rows": rows}
    write_results("train_layout", data, markdown(rows, args))


if __name__ == "__main__":
    main()
