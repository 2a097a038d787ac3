"""``bislim6d synth`` where nothing can render ends at once in one line, never in a worker
pool that restarts failing workers forever."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import cv2
import pytest

from bislim6d.export.synth import pipeline
from bislim6d.runtime.cli import main
from bislim6d.runtime.errors import Bislim6dError


def test_synth_without_moderngl_fails_before_any_work(box_ply: Path, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "moderngl", None)  # `import moderngl` now fails
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info:
        main(["synth", str(box_ply), str(out), "--n", "4", "--workers", "2", "--quiet"])
    assert exit_info.value.code == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line == (
        'Error: bislim6d synth needs moderngl, which is missing: pip install "bislim6d[train]"'
    )
    assert not out.exists()


def test_a_worker_that_cannot_start_ends_the_run(monkeypatch) -> None:
    """Whatever a worker's start raises is kept and raised by its first task (a raising
    initialiser would make the pool start a new worker, forever)."""

    def broken(job, objects):
        raise ImportError("No module named 'moderngl'")

    monkeypatch.setattr(pipeline, "ImageRenderer", broken)
    monkeypatch.setattr(pipeline, "_INIT_ERROR", None)
    threads = cv2.getNumThreads()
    try:
        pipeline._init_worker(None, [])
    finally:
        cv2.setNumThreads(threads)
    with pytest.raises(Bislim6dError, match="render worker could not start: ImportError"):
        pipeline._work([0])


class _DiesWhenUnpickled:
    """Pickles in the parent; unpickling it (in a worker, at its start) ends that process."""

    def __reduce__(self):
        return os._exit, (3,)


def test_a_worker_that_dies_ends_the_run_instead_of_hanging() -> None:
    """A worker killed by a native crash must not leave the parent waiting for its task."""
    with pytest.raises(Bislim6dError, match="render worker died.*rerun the same command"):
        list(pipeline._run(None, [_DiesWhenUnpickled()], [0, 1, 2], workers=2))
