from pathlib import Path

import numpy as np
import pytest

from bislim6d.runtime.detection import Detection
from bislim6d.runtime.results import (
    OutputExistsError,
    bop_csv_rows,
    frame_ids,
    next_run_dir,
    prepare_output_dir,
)  # fmt: skip


@pytest.mark.parametrize(
    ("path", "ids"),
    [
        ("data/lmo/test/000002/rgb/000017.png", (2, 17)),
        ("x/000005/gray/000003.jpg", (5, 3)),
        ("photos/42.jpg", (0, 42)),
        ("photos/cat.jpg", (0, 7)),
        ("000002/images/000017.png", (0, 17)),
    ],
)
def test_frame_ids(path, ids):
    assert frame_ids(Path(path), fallback_im_id=7) == ids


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


def test_run_dirs(tmp_path):
    assert next_run_dir(tmp_path) == tmp_path / "exp"
    (tmp_path / "exp").mkdir()
    assert next_run_dir(tmp_path) == tmp_path / "exp"  # empty folders are reused
    (tmp_path / "exp" / "file").write_text("x")
    assert next_run_dir(tmp_path) == tmp_path / "exp2"
    with pytest.raises(OutputExistsError, match="not empty"):
        prepare_output_dir(tmp_path / "exp", exist_ok=False)
    assert prepare_output_dir(tmp_path / "exp", exist_ok=True) == tmp_path / "exp"
