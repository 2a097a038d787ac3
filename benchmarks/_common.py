"""What the benchmark scripts share: where the repository and the shared data are, and
how results are written (``benchmarks/results/NAME.{json,md}``)."""

from __future__ import annotations

import json
import os
from pathlib import Path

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
