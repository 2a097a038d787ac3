"""Writing a run's files: BOP CSV rows, the appended results file, atomic writes."""

import errno
import os

import numpy as np
import pytest

from bislim6d.runtime import results
from bislim6d.runtime.detection import Detection
from bislim6d.runtime.results import (
    BopResultsFile,
    OutputWriteError,
    bop_csv_rows,
    check_writable,
    check_writable_file,
    write_text_atomic,
)  # fmt: skip


def test_bop_csv_rows_skip_unposed_detections():
    R = np.arange(9.0).reshape(3, 3)
    common = dict(class_id=0, name="a", keypoints=np.zeros((9, 2)), box=np.zeros(4))
    dets = [
        Detection(obj_id=5, score=0.9, R=R, t=np.array([1.0, 2, 3]), pose_ok=True, **common),
        Detection(obj_id=6, score=0.8, R=np.eye(3), t=np.zeros(3), pose_ok=False, **common),
    ]
    (row,) = bop_csv_rows(2, 17, dets, 0.025)
    scene, im, obj, score, r, t, time = row.split(",")
    assert (scene, im, obj, float(score), float(time)) == ("2", "17", "5", 0.9, 0.025)
    assert [float(v) for v in r.split()] == list(range(9))
    assert [float(v) for v in t.split()] == [1, 2, 3]


def test_results_file_is_readable_while_it_grows_and_renamed_at_the_end(tmp_path):
    path = tmp_path / "results_bop.csv"
    csv = BopResultsFile(path)
    csv.append(["1,2,3"])
    partial = tmp_path / "results_bop.csv.partial"
    assert partial.read_text() == f"{results.BOP_CSV_HEADER}\n1,2,3\n"  # flushed per image
    csv.append([])
    csv.close()
    csv.close()  # closing twice is harmless
    assert path.read_text().splitlines() == [results.BOP_CSV_HEADER, "1,2,3"]
    assert not partial.exists()


class _ShortWrites:
    """A raw file whose writes stop half way, as on a full disk."""

    def __init__(self, file):
        self.file = file

    def write(self, data):
        return self.file.write(data[: len(data) // 2])

    def __getattr__(self, name):
        return getattr(self.file, name)


def test_results_file_keeps_whole_images_when_the_disk_fills(tmp_path):
    csv = BopResultsFile(tmp_path / "results_bop.csv")
    csv.append(["1,1,1"])
    csv.file = _ShortWrites(csv.file)
    with pytest.raises(OutputWriteError, match="results_bop.csv: cannot write"):
        csv.append(["2,2,2", "2,2,3"])
    csv.file = csv.file.file
    csv.close()
    lines = (tmp_path / "results_bop.csv").read_text().splitlines()
    assert lines == [results.BOP_CSV_HEADER, "1,1,1"]


def test_atomic_write_leaves_no_temporary_file_on_failure(tmp_path, monkeypatch):
    def full_disk(*args):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(results.os, "replace", full_disk)
    with pytest.raises(OutputWriteError, match="a.json: cannot write .No space left on device"):
        write_text_atomic(tmp_path / "a.json", "{}")
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_takes_names_of_255_bytes(tmp_path):
    path = tmp_path / ("x" * 250 + ".json")  # the temporary name is short
    write_text_atomic(path, "{}")
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_unwritable_places_fail_before_any_work(tmp_path):
    regular = tmp_path / "file"
    regular.write_text("x")
    for folder in (regular / "sub", "/proc/bislim6d-test"):
        with pytest.raises(OutputWriteError, match="cannot create this folder"):
            check_writable(type(tmp_path)(folder))
    with pytest.raises(OutputWriteError, match="is a folder"):
        check_writable_file(tmp_path)
    check_writable_file(tmp_path / "new" / "report.json")
    assert list((tmp_path / "new").iterdir()) == []
