"""How tracking follows objects between network passes (issue 20): follow settings
compared on rendered sequences that choose settings, never on the reported ones.

For each follow setting (``--settings`` JSON: overrides of ``tracking.FOLLOW_SETTINGS``;
the first row is ``FOLLOW_SETTINGS`` itself), MODEL tracks every sequence of each
``--sequence`` dataset (``bislim6d synth --sequence``) with ``--detect-every N``, the
detection frames refined with the default settings, at most one detection per class.
Reports ADD(-S), 2D and 5cm5deg (percent, means over the objects), the median ms of the
followed frames and the pipeline FPS (``region_refine.sequence_scores``). Writes
``benchmarks/results/NAME.{md,json}`` (default follow_selection).

Usage: python benchmarks/follow_selection.py MODEL --sequence DIR [--sequence DIR ...]
       [--settings JSON ...] [--detect-every 10] [--threads 2] [--name NAME] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import asdict, replace
from pathlib import Path

from _common import REPO, add_results_option, cpu_label, synth_command, write_results
from region_refine import sequence_scores

from bislim6d.runtime.region import RegionSettings
from bislim6d.runtime.tracking import FOLLOW_SETTINGS


def follow_settings(overrides: dict) -> RegionSettings:
    """FOLLOW_SETTINGS with ``overrides`` (lists become tuples, as RegionSettings holds)."""
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()}
    return replace(FOLLOW_SETTINGS, **values)


def label(settings: RegionSettings) -> str:
    """``steps 1, 1; ring 20; prior 0; retake 1`` of a follow setting."""
    retake = ", ".join(map(str, settings.histogram_refresh)) or "none"
    steps = ", ".join(f"{v:g}" for v in settings.scales)
    prior = settings.histogram_prior
    return f"steps {steps}; ring {settings.ring}; prior {prior:g}; retake {retake}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", type=Path)
    parser.add_argument("--sequence", type=Path, action="append", required=True)
    parser.add_argument("--settings", type=json.loads, action="append", default=[])
    parser.add_argument("--detect-every", type=int, default=10)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--name", default="follow_selection")
    add_results_option(parser)
    args = parser.parse_args()
    choices = [FOLLOW_SETTINGS] + [follow_settings(o) for o in args.settings]
    rows, labels = [], []
    for follow in choices:
        for root in args.sequence:
            (row,) = sequence_scores(
                args.model, root, args.threads, args.detect_every, RegionSettings(),
                follow, modes=("track",),
            )  # fmt: skip
            rows.append({"follow": asdict(follow), "sequence": str(root), **row})
            labels.append(label(follow))
            print(labels[-1], root, row, flush=True)
    model = os.path.relpath(args.model.resolve(), REPO)
    flags = "".join(f" --sequence {root}" for root in args.sequence)
    flags += "".join(f" --settings '{json.dumps(o)}'" for o in args.settings)
    lines = [
        f"# Follow settings for tracking ({cpu_label()}, {args.threads} threads)",
        "",
        f"`python benchmarks/follow_selection.py {model}{flags} --detect-every "
        f"{args.detect_every}`: tracking with `--detect-every {args.detect_every}`, rates in "
        "percent (means over the objects), the median ms of the followed frames and the "
        "pipeline FPS (mean over all frames, first inferences included). Sequences:",
        "",
        *(f"- `{synth_command(root)}`" for root in args.sequence),
        "",
        "| follow | sequence | ADD(-S) 0.1 d | 2D proj 5 px | 5cm5deg | followed ms | FPS |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for row, follow_label in zip(rows, labels, strict=True):
        followed = row.get("followed_ms", float("nan"))
        lines.append(
            f"| {follow_label} | `{row['sequence']}` | {row['add_s_01d']:.1f} | "
            f"{row['proj_5px']:.1f} | {row['5cm5deg']:.1f} | {followed:.1f} | {row['fps']:.1f} |"
        )
    data = {"model": model, "cpu": cpu_label(), "threads": args.threads, "rows": rows}
    write_results(args.name, data, lines, args.out)


if __name__ == "__main__":
    main()
