"""Training step time under each value of one setting: by default channels_last (NHWC)
against contiguous (NCHW) activations (``schedule.memory_format``); with ``--compare
schedule.amp=off,bf16`` fp32 against bf16 autocast, and so on.

Trains each given config with the real CLI (``bislim6d train CONFIG --no-val``) for a
few short epochs, once per value, in alternating rounds, and reads the last epoch's wall
seconds from log.csv (the first epoch warms up), so data loading, augmentation, forward,
backward and the optimiser step are all counted. Writes
``benchmarks/results/NAME.{md,json}`` (NAME: ``--name``, default train_layout).

Usage: python benchmarks/train_layout.py CONFIG [CONFIG ...] [--epochs 2]
       [--epoch-size 64] [--rounds 2] [--threads 2] [--set KEY=VALUE ...]
       [--compare KEY=VALUE,VALUE ...] [--name NAME]
"""

from __future__ import annotations

import argparse
import csv
import re
import shutil
import statistics
import subprocess
import tempfile
from pathlib import Path

from _common import BISLIM6D, cpu_label, write_results

from bislim6d.export.config import load_config
from bislim6d.runtime.benchmark import machine_info

#: NCHW first: the reference the NHWC layout is measured against
DEFAULT_COMPARE = "schedule.memory_format=contiguous,channels_last"


def compared(spec: str) -> tuple[str, list[str]]:
    """``KEY=V1,V2,...`` -> (KEY, [V1, V2, ...]); the first value is the reference."""
    key, _, values = spec.partition("=")
    if not key or len(values.split(",")) < 2:
        raise SystemExit(f"--compare {spec!r}: expected KEY=VALUE,VALUE[,...]")
    return key, values.split(",")


def epoch_seconds(config: Path, value: str, out: Path, args: argparse.Namespace) -> float:
    """Wall seconds of the last epoch of one short run of ``config`` with the compared
    setting at ``value``."""
    settings = {
        "schedule.epochs": args.epochs,
        "schedule.epoch_size": args.epoch_size,
        "schedule.threads": args.threads,
        args.key: value,
    }
    command = [BISLIM6D, "train", str(config)]
    command += ["--out", str(out), "--no-val"]
    command += [a for key, value in settings.items() for a in ("--set", f"{key}={value}")]
    command += [a for extra in args.set for a in ("--set", extra)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-2000:]}")
    with open(out / "log.csv", newline="") as f:
        return float(list(csv.DictReader(f))[-1]["seconds"])


def timed_rows(args: argparse.Namespace, work: Path) -> list[dict]:
    """One row per (config, value): median last-epoch seconds over the rounds."""
    seconds: dict[tuple[str, str], list[float]] = {}
    for round_index in range(args.rounds):
        for config in args.configs:
            for index, value in enumerate(args.values):
                out = work / f"{config.stem}_{index}_{round_index}"
                seconds.setdefault((str(config), value), []).append(
                    epoch_seconds(config, value, out, args)
                )
                shutil.rmtree(out, ignore_errors=True)
    return [
        {
            "config": config,
            args.key: value,
            "epoch_seconds": values,
            "median_epoch_seconds": statistics.median(values),
            "seconds_per_step": statistics.median(values) / steps_per_epoch(config, args),
        }
        for (config, value), values in seconds.items()
    ]


def steps_per_epoch(config: str, args: argparse.Namespace) -> int:
    """Optimiser steps in one of the runs' epochs (--epoch-size over the batch size)."""
    return args.epoch_size // load_config(config, tuple(args.set)).schedule.batch_size


def shell_word(text: str) -> str:
    """``text`` as one word of a shell command: double-quoted where it holds anything
    beyond letters, digits and ``_.,=/:-`` (e.g. YAML's quotes in ``schedule.amp='off'``)."""
    return text if re.fullmatch(r"[\w.,=/:-]+", text) else f'"{text}"'


def markdown(rows: list[dict], args: argparse.Namespace) -> list[str]:
    extra = "".join(f" --set {shell_word(s)}" for s in args.set)
    if args.compare != DEFAULT_COMPARE:
        extra += f" --compare {shell_word(args.compare)}"
    if args.name != "train_layout":
        extra += f" --name {args.name}"
    configs = " ".join(str(c) for c in args.configs)
    reference = args.values[0]
    lines = [
        f"# Training step time by {args.key} ({cpu_label()}, {args.threads} threads)",
        "",
        f"`python benchmarks/train_layout.py {configs} --epochs {args.epochs} "
        f"--epoch-size {args.epoch_size} --rounds {args.rounds} --threads {args.threads}"
        f"{extra}`: `bislim6d train CONFIG --no-val`, wall seconds of the last of "
        f"{args.epochs} epochs of {args.epoch_size} samples (data loading included), "
        f"median of {args.rounds} alternating rounds.",
        "",
        f"| config | {args.key} | s / epoch | s / step | vs {reference} |",
        "|---|---|---:|---:|---:|",
    ]
    reference_seconds = {
        r["config"]: r["median_epoch_seconds"] for r in rows if r[args.key] == reference
    }
    for r in rows:
        speedup = reference_seconds[r["config"]] / r["median_epoch_seconds"]
        lines.append(
            f"| `{r['config']}` | {r[args.key]} | {r['median_epoch_seconds']:.1f} | "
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
    parser.add_argument(
        "--compare",
        default=DEFAULT_COMPARE,
        help="KEY=VALUE,VALUE[,...]: the setting timed at each value, the first the reference",
    )
    parser.add_argument("--name", default="train_layout", help="results file name")
    args = parser.parse_args()
    args.key, args.values = compared(args.compare)
    work = Path(tempfile.mkdtemp(prefix="bislim6d_layout_"))
    try:
        rows = timed_rows(args, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    settings = {**vars(args), "configs": [str(c) for c in args.configs]}
    data = {"settings": settings, "machine": machine_info(), "rows": rows}
    write_results(args.name, data, markdown(rows, args))


if __name__ == "__main__":
    main()
