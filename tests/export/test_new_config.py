"""``bislim6d new-config``: a starter config that ``train`` loads and runs as written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from bislim6d.export.config import load_config
from bislim6d.export.new_config import input_size

from .test_cli import assert_one_error_line, run_main

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "lmo_synth"
NAMES = "ape,can,cat,driller,duck,eggbox,glue,holepuncher"


@pytest.fixture
def renders(tmp_path) -> Path:
    """The example renders as synth leaves them: with the photos it rendered with."""
    root = tmp_path / "data" / "renders"
    shutil.copytree(EXAMPLE, root)
    photos = tmp_path / "data" / "photos"
    photos.mkdir()
    cv2.imwrite(str(photos / "a.jpg"), np.full((64, 64, 3), 128, np.uint8))
    settings = {"size": [640, 480], "backgrounds": [str(photos / "a.jpg")]}
    (root / "synth_settings.json").write_text(json.dumps(settings))
    return root


def test_input_size_keeps_the_image_scale_up_to_640_px_in_multiples_of_32():
    assert input_size(640, 480) == (480, 640)
    assert input_size(320, 250) == (256, 320)  # 250 rounds up to 256
    assert input_size(1280, 720) == (384, 640)  # half scale: 360 rows round up to 384
    assert input_size(480, 640) == (640, 480)  # portrait


def test_the_config_names_the_objects_data_and_recipe_and_loads(renders, tmp_path):
    split = tmp_path / "data" / "val.txt"
    split.write_text("0/0\n0/1\n")
    config = tmp_path / "data" / "configs" / "mine.yaml"
    code, out, _ = run_main(
        "new-config", renders, config, "--real", renders, "--val", renders,
        "--val-split-file", split, "--names", NAMES,
    )  # fmt: skip
    assert code == 0 and out == [f"Wrote {config}; train it with: bislim6d train {config}"]
    text = config.read_text()
    assert '{root: "../renders", weight: 0.5}' in text  # relative to the config's folder
    cfg = load_config(config)
    assert cfg.name == "mine"
    assert cfg.obj_ids == [1, 5, 6, 8, 9, 10, 11, 12]
    assert cfg.class_names == NAMES.split(",")
    assert (cfg.network, cfg.size, cfg.backbone) == ("bislim", "n", "efficientnet-lite0")
    assert cfg.direct_pose and cfg.schedule.freeze_blocks == 6
    assert tuple(cfg.input_size) == (480, 640) and tuple(cfg.crop_size) == (320, 320)
    assert [Path(s.root) for s in cfg.data.train] == [renders, renders]
    assert [s.weight for s in cfg.data.train] == [0.5, 0.5]
    assert Path(cfg.data.val.root) == renders and Path(cfg.data.val.split_file) == split
    assert Path(cfg.data.occluders) == tmp_path / "data" / "photos"


def test_class_names_default_to_the_mesh_names_synth_recorded(renders, tmp_path):
    info_path = renders / "models" / "models_info.json"
    info = json.loads(info_path.read_text())
    config = tmp_path / "a.yaml"
    assert run_main("new-config", renders, config)[0] == 0
    assert load_config(config).class_names == [f"obj_{int(k):06d}" for k in sorted(info, key=int)]
    for key in info:
        info[key]["name"] = f"thing{key}"
    info_path.write_text(json.dumps(info))
    assert run_main("new-config", renders, config, "--force")[0] == 0
    assert load_config(config).class_names == [f"thing{k}" for k in sorted(info, key=int)]


def test_the_written_config_trains(renders, tmp_path):
    config = tmp_path / "small.yaml"
    code, _, err = run_main(
        "new-config", renders, config, "--backbone", "cspdarknet", "--input-size", "192x256"
    )
    assert code == 0, err
    assert "crop_size: null" in config.read_text()  # the input is smaller than the windows
    small = ("schedule.workers=0", "schedule.threads=1", "schedule.batch_size=2")
    args = [a for s in small for a in ("--set", s)]
    code, _, err = run_main("train", config, "--max-steps", 1, "--out", tmp_path / "run", *args)
    assert code == 0, err
    assert (tmp_path / "run" / "last.pt").is_file()


def test_bad_input_is_one_error_line_and_writes_nothing(renders, tmp_path):
    config = tmp_path / "c.yaml"
    result = run_main("new-config", renders, config, "--names", "a,b")
    assert_one_error_line(result, "2 names for the 8 objects", "ids [1, 5, 6")
    result = run_main("new-config", renders, config, "--names", ",".join(["ape"] * 8))
    assert_one_error_line(result, "each object needs its own name", usage=True)
    result = run_main("new-config", tmp_path, config)
    assert_one_error_line(result, "no models/models_info.json", "bislim6d synth output")
    result = run_main(
        "new-config", renders, config, "--real-split-file", renders / "synth_settings.json"
    )
    assert_one_error_line(result, "--real-split-file needs --real", usage=True)
    result = run_main("new-config", renders, config, "--input-size", "100x200")
    assert_one_error_line(result, "multiples of 32", usage=True)
    assert not config.exists()
    config.write_text("mine")
    assert_one_error_line(run_main("new-config", renders, config), "exists: pass --force")
    assert config.read_text() == "mine"
