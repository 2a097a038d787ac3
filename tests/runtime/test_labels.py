import numpy as np
import pytest

from bislim6d.runtime.errors import DatasetError
from bislim6d.runtime.labels import Label, format_labels, read_labels, write_labels


def test_round_trip_and_format(tmp_path):
    rng = np.random.default_rng(0)
    labels = [Label(3, rng.uniform(0, 480, (9, 2))), Label(0, rng.uniform(0, 480, (9, 2)))]
    path = tmp_path / "000001.txt"
    write_labels(path, labels, (480, 640))
    back = read_labels(path, (480, 640))
    assert [b.class_id for b in back] == [3, 0]
    for a, b in zip(labels, back, strict=True):
        np.testing.assert_allclose(a.keypoints, b.keypoints, atol=1e-3)
    values = [float(v) for v in path.read_text().splitlines()[0].split()]
    kp = labels[0].keypoints / [640, 480]
    assert values[1:3] == pytest.approx(kp[0], abs=1e-6)  # normalised by width, height
    assert values[19:] == pytest.approx(np.ptp(kp, axis=0), abs=1e-6)  # x_range, y_range


def test_empty_and_malformed(tmp_path):
    assert format_labels([], (10, 10)) == ""
    bad = tmp_path / "bad.txt"
    bad.write_text("0 0.1 0.2\n")
    with pytest.raises(DatasetError, match=r"bad.txt:1: 3 values"):
        read_labels(bad, (10, 10))
    bad.write_text("0 a b\n")
    with pytest.raises(DatasetError, match="not numbers"):
        read_labels(bad, (10, 10))
