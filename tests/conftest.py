"""Shared fixtures: where the read-only reference data (``../shared``) is.

``BISLIM6D_SHARED`` overrides the location; tests that need it skip with a clear reason
when it is absent, so the suite passes on a fresh clone.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def shared_path() -> Path:
    """The shared reference folder (may not exist)."""
    return Path(os.environ.get("BISLIM6D_SHARED", REPO_ROOT / ".." / "shared")).resolve()


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    path = shared_path()
    if not path.is_dir():
        pytest.skip(f"shared reference data not found at {path} (set BISLIM6D_SHARED)")
    return path


@pytest.fixture(scope="session")
def lmo_dir(shared_dir: Path) -> Path:
    path = shared_dir / "data" / "lmo"
    if not (path / "models" / "models_info.json").is_file():
        pytest.skip(f"LM-O test images not found at {path}")
    return path
