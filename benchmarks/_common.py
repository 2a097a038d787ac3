"""What the benchmark scripts share: where the repository and the shared data are, and
how results are written (``benchmarks/results/NAME.{json,md}``)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from bislim6d.runtime.results import write_text_atomic

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("BISLIM6D_SHARED", REPO / ".." / "shared")).resolve()
RESULTS = REPO / "benchmarks" / "results"


def write_results(name: str, data: dict, markdown_lines: list[str], out: Path = RESULTS) -> None:
    """Write out/name.json (data) and out/name.md (the lines) atomically; print the lines."""
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / f"{name}.json", json.dumps(data, indent=1))
    write_text_atomic(out / f"{name}.md", "\n".join(markdown_lines) + "\n")
    print("\n".join(markdown_lines))


def calibration_folder(work: Path, split: str = "train.txt") -> Path:
    """A new folder ``work/calibration`` of links to the real LM-O frames of ``split``
    (a file in ``splits/``), for INT8 calibration."""
    lmo = SHARED / "data" / "lmo"
    folder = work / "calibration"
    folder.mkdir()
    for name in (lmo / "splits" / split).read_text().split():
        scene, image = name.split("/")
        (folder / f"{scene}_{image}.png").symlink_to(lmo / "test" / scene / "rgb" / f"{image}.png")
    return folder


def alternating_medians(sessions: dict, feed: dict, rounds: int, runs: int = 10) -> dict:
    """Median ms of ``session.run(None, feed)`` per name of ``sessions`` (onnxruntime or
    anything with that method), timed in alternating rounds of ``runs`` runs after 5
    warm-up runs each, so that machine noise falls on every session alike."""
    times: dict[str, list[float]] = {name: [] for name in sessions}
    for session in sessions.values():
        for _ in range(5):
            session.run(None, feed)
    for _ in range(rounds):
        for name, session in sessions.items():
            for _ in range(runs):
                start = time.perf_counter()
                session.run(None, feed)
                times[name].append(1e3 * (time.perf_counter() - start))
    return {name: float(np.median(values)) for name, values in times.items()}
