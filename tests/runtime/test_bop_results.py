"""The BOP results CSV: what ``results.bop_csv_rows`` writes, ``read_bop_results`` reads."""

import cv2
import numpy as np
import pytest

from bislim6d.runtime.bop_results import read_bop_results
from bislim6d.runtime.detection import Detection
from bislim6d.runtime.errors import DatasetError
from bislim6d.runtime.results import BOP_CSV_HEADER, bop_csv_rows


def detection(obj_id, score, rotvec, t, pose_ok=True):
    R = cv2.Rodrigues(np.asarray(rotvec, np.float64))[0]
    return Detection(0, obj_id, "x", score, np.zeros((9, 2)), R, np.asarray(t, float),
                     np.zeros(4), pose_ok)  # fmt: skip


def test_written_rows_read_back(tmp_path):
    dets = [detection(5, 0.875, [0.1, -0.2, 0.3], [12.5, -3.25, 810.0]),
            detection(8, 0.5, [0, 0, 0], [0, 0, 500]),
            detection(9, 0.4, [0, 0, 0], [0, 0, 0], pose_ok=False)]  # fmt: skip
    rows = bop_csv_rows(2, 17, dets, 0.021) + bop_csv_rows(3, 4, dets[:1], 0.019)
    path = tmp_path / "results_bop.csv"
    path.write_text("\n".join([BOP_CSV_HEADER, *rows]) + "\n")
    results = read_bop_results(path)
    assert [(r.scene_id, r.im_id, r.obj_id) for r in results] == [(2, 17, 5), (2, 17, 8), (3, 4, 5)]
    np.testing.assert_allclose(results[0].R, dets[0].R, atol=1e-8)
    np.testing.assert_allclose(results[0].t, dets[0].t, atol=1e-4)
    assert results[0].score == 0.875 and results[2].time == pytest.approx(0.019)


def test_file_without_header_and_bop_toolkit_time(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("1,2,3,0.5,1 0 0 0 1 0 0 0 1,0 0 100,-1\n")
    (result,) = read_bop_results(path)
    assert result.time == -1 and np.array_equal(result.R, np.eye(3))


@pytest.mark.parametrize(
    ("line", "says"),
    [
        ("1,2,3,0.5,1 0 0 0 1 0 0 0 1,0 0 100", "7 fields"),
        ("1,2,x,0.5,1 0 0 0 1 0 0 0 1,0 0 100,1", "obj_id"),
        ("1,-2,3,0.5,1 0 0 0 1 0 0 0 1,0 0 100,1", "im_id"),
        ("1,2,3,high,1 0 0 0 1 0 0 0 1,0 0 100,1", "score"),
        ("1,2,3,0.5,1 0 0 0 1 0 0 0,0 0 100,1", "R must be 9"),
        ("1,2,3,0.5,1 0 0 0 1 0 0 0 1,0 0 nan,1", "t must be 3"),
    ],
)
def test_malformed_lines_are_named(tmp_path, line, says):
    path = tmp_path / "r.csv"
    path.write_text(f"{BOP_CSV_HEADER}\n{line}\n")
    with pytest.raises(DatasetError, match=says) as info:
        read_bop_results(path)
    assert f"{path}:2" in str(info.value)


def test_missing_results_file(tmp_path):
    with pytest.raises(DatasetError, match="not found"):
        read_bop_results(tmp_path / "none.csv")
