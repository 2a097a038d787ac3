"""What the benchmark scripts share: where the repository and the shared data are, and
how results are written (``benchmarks/results/NAME.{json,md}``)."""

from __future__ import annotations

import json
import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("BISLIM6D_SHARED", REPO / ".." / "shared")).resolve()
RESULTS = REPO / "benchmarks" / "results"


def write_results(name: str, data: dict, markdown_lines: list[str]) -> None:
    """Write RESULTS/name.json (data) and RESULTS/name.md (the lines), and print the lines."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(data, indent=1))
    (RESULTS / f"{name}.md").write_text("\n".join(markdown_lines) + "\n")
    print("\n".join(markdown_lines))
