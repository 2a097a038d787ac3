"""Malformed BOP datasets: every problem is one DatasetError naming the file."""

import json

import numpy as np
import pytest

from bislim6d.runtime.bop import BopDataset, read_split_file
from bislim6d.runtime.errors import DatasetError
from bislim6d.runtime.evaluation import read_targets

from .bop_fixture import write_bop_dataset
from .helpers import make_spec

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
POSE = (np.eye(3), np.array([0.0, 0, 1000]))


@pytest.fixture
def root(tmp_path):
    spec = make_spec(2)
    image = np.zeros((48, 64, 3), np.uint8)
    frames = [(image, K, [(0, *POSE), (1, *POSE)]), (image, K, [(1, *POSE)])]
    root = write_bop_dataset(tmp_path / "bop", spec, frames)
    scene = root / "test" / "000001"
    info = {str(i): [{"bbox_obj": [0, 0, 5, 5], "visib_fract": 0.5}] * 2 for i in range(2)}
    (scene / "scene_gt_info.json").write_text(json.dumps(info))
    return root


def edit(path, change):
    """Apply ``change`` to the JSON document in ``path``."""
    document = json.loads(path.read_text())
    path.write_text(json.dumps(change(document)))


def refused(root, *args, **kwargs):
    with pytest.raises(DatasetError) as info:
        BopDataset(root, *args, **kwargs)
    assert "\n" not in str(info.value)
    return str(info.value)


def test_the_fixture_reads(root):
    dataset = BopDataset(root)
    assert len(dataset) == 2 and dataset[0].gt[0].visib_fract == 0.5


def test_nonexistent_split(root):
    message = refused(root, "nonexistent")
    assert "nonexistent: split folder not found" in message and "test" in message


@pytest.mark.parametrize("kind", ["missing", "folder", "binary", "bad-line"])
def test_bad_split_file(root, tmp_path, kind):
    path = tmp_path / "split.txt"
    if kind == "folder":
        path.mkdir()
    elif kind == "binary":
        path.write_bytes(b"\xff\xfe\x00")
    elif kind == "bad-line":
        path.write_text("1/0\n000001/abc\n")
    message = refused(root, split_file=path)
    assert str(path) in message


@pytest.mark.parametrize(
    ("content", "says"),
    [(None, "not found"), ("folder", "folder"), ("{}", "list"), ('[{"scene_id": 1}]', "entry 0"),
     ('[{"scene_id": "1", "im_id": 0, "obj_id": 10, "inst_count": 1}]', "entry 0"),
     ("[[1, 2, 3, 4]]", "entry 0"), ("[", "not valid JSON")],
)  # fmt: skip
def test_bad_targets(tmp_path, content, says):
    path = tmp_path / "targets.json"
    if content == "folder":
        path.mkdir()
    elif content is not None:
        path.write_text(content)
    with pytest.raises(DatasetError, match=says) as info:
        read_targets(path)
    assert str(path) in str(info.value)


GT = "test/000001/scene_gt.json"
INFO = "test/000001/scene_gt_info.json"
CAMERA = "test/000001/scene_camera.json"
MODELS = "models/models_info.json"


def first_instance(change):
    def apply(document):
        change(document["0"][0])
        return document

    return apply


@pytest.mark.parametrize(
    ("file", "change", "says"),
    [
        (GT, lambda d: {"zero": d["0"], "1": d["1"]}, "not an image id"),
        (GT, lambda d: {"-1": d["0"]}, "not an image id"),
        (GT, lambda d: [d["0"]], "object keyed by image id"),
        (GT, lambda d: {"0": "none"}, "list of instances"),
        (GT, lambda d: {"0": [7]}, "instance 0"),
        (GT, first_instance(lambda e: e.update(cam_R_m2c=["1"] * 9)), "cam_R_m2c"),
        (GT, first_instance(lambda e: e.update(cam_R_m2c=[1] * 4)), "cam_R_m2c"),
        (GT, first_instance(lambda e: e.update(cam_R_m2c=[0] * 9)), "not a rotation"),
        (GT, first_instance(lambda e: e.update(cam_t_m2c=[0, 0, float("nan")])), "cam_t_m2c"),
        (GT, first_instance(lambda e: e.update(obj_id="10")), "obj_id"),
        (GT, first_instance(lambda e: e.pop("cam_t_m2c")), "cam_t_m2c"),
        (CAMERA, lambda d: {**d, "0": {"cam_K": [500, 0, 320, 0]}}, "right shape"),
        (CAMERA, lambda d: {**d, "0": {"cam_K": [-500, 0, 320, 0, 500, 240, 0, 0, 1]}}, "positive"),
        (CAMERA, lambda d: [1, 2], "object keyed by image id"),
        (INFO, lambda d: [1], "object keyed by image id"),
        (INFO, lambda d: {**d, "0": {"bbox_obj": [1, 2]}}, "list of instances"),
        (INFO, lambda d: {**d, "0": [5]}, "instance 0"),
        (INFO, lambda d: {**d, "0": [{"bbox_obj": [1, 2, 3]}]}, "bbox_obj"),
        (INFO, lambda d: {**d, "0": [{"visib_fract": "a"}]}, "visib_fract"),
        (INFO, lambda d: {**d, "0": [{"visib_fract": 1.5}]}, "visib_fract"),
        (MODELS, lambda d: {**d, "10": {**d["10"], "symmetries_discrete": [[1] * 5]}}, "symmetry"),
        (MODELS, lambda d: {**d, "10": {**d["10"], "symmetries_discrete": 5}}, "lists"),
        (MODELS, lambda d: {**d, "10": {**d["10"], "symmetries_continuous": [{"axis": [0, 1]}]}},
         "continuous symmetry"),
        (MODELS, lambda d: {**d, "10": {**d["10"], "diameter": -5}}, "diameter"),
        (MODELS, lambda d: {**d, "10": {**d["10"], "diameter": "big"}}, "diameter"),
        (MODELS, lambda d: {**d, "10": {**d["10"], "size_x": -1}}, "sizes"),
        (MODELS, lambda d: {k: v for k, v in d.items() if k != "10"} | {"ten": d["10"]},
         "not an object id"),
        (MODELS, lambda d: {**d, "10": [1, 2]}, "expected an object"),
        (MODELS, lambda d: {"10": {"diameter": 5}}, "lacks min_x"),
    ],
)  # fmt: skip
def test_malformed_dataset_file_is_named(root, file, change, says):
    edit(root / file, change)
    message = refused(root)
    assert file.split("/")[-1] in message and says in message, message


def test_deeply_nested_json(root):
    (root / GT).write_text("[" * 100000 + "]" * 100000)
    assert "nested too deeply" in refused(root)


def test_split_file_with_byte_order_mark_and_crlf(root, tmp_path):
    path = tmp_path / "split.txt"
    path.write_bytes(b"\xef\xbb\xbf000001/000001\r\n1 / 0\r\n")
    assert [f.im_id for f in BopDataset(root, split_file=path)] == [1, 0]


def test_split_file_lines_must_be_numbers(tmp_path):
    path = tmp_path / "split.txt"
    path.write_text("# comment\n000001/000002\n\n1/x\n")
    with pytest.raises(DatasetError, match=r"split\.txt:4"):
        read_split_file(path)
