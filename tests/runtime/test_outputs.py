"""The output folder: run folders, overlap with the inputs, stale results, names, ids."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from bislim6d.runtime.outputs import (
    FrameIdError,
    OutputExistsError,
    OutputNames,
    assign_frame_ids,
    next_run_dir,
    prepare_output_dir,
    refuse_overlap,
    remove_stale,
)  # fmt: skip
from bislim6d.runtime.results import OutputWriteError


def test_run_dirs(tmp_path):
    assert next_run_dir(tmp_path) == tmp_path / "exp"
    (tmp_path / "exp").mkdir()
    assert next_run_dir(tmp_path) == tmp_path / "exp"  # empty folders are reused
    (tmp_path / "exp" / "file").write_text("x")
    assert next_run_dir(tmp_path) == tmp_path / "exp2"
    with pytest.raises(OutputExistsError, match="not empty"):
        prepare_output_dir(tmp_path / "exp", exist_ok=False)
    assert prepare_output_dir(tmp_path / "exp", exist_ok=True) == tmp_path / "exp"
    assert sorted(p.name for p in (tmp_path / "exp").iterdir()) == ["file"]  # probe removed
    with pytest.raises(OutputExistsError, match="not a folder"):
        prepare_output_dir(tmp_path / "exp" / "file", exist_ok=True)
    with pytest.raises(OutputWriteError, match="cannot create this folder"):
        prepare_output_dir(tmp_path / "exp" / "file" / "sub", exist_ok=True)


def test_overlap_with_the_inputs(tmp_path):
    images = tmp_path / "images"
    (images / "sub").mkdir(parents=True)
    (tmp_path / "link").symlink_to(images)
    for out in (images, tmp_path / "link", tmp_path, tmp_path / "images" / ".."):
        with pytest.raises(OutputExistsError, match="the input folder"):
            refuse_overlap(out, images, inside_ok=True)
    refuse_overlap(images / "sub", images, inside_ok=True)
    with pytest.raises(OutputExistsError, match="is inside the input folder"):
        refuse_overlap(images / "sub", images, inside_ok=False)
    refuse_overlap(tmp_path / "elsewhere", images, inside_ok=False)


def test_stale_results_of_an_earlier_run_are_removed(tmp_path):
    document = {"image": "a.png", "scene_id": 0, "im_id": 1, "detections": []}
    (tmp_path / "json" / "sub").mkdir(parents=True)
    (tmp_path / "json" / "old.png.json").write_text(json.dumps(document))
    (tmp_path / "json" / "sub" / "old.png.json").write_text(json.dumps(document))
    (tmp_path / "json" / "mine.json").write_text('{"not": "a predict document"}')
    (tmp_path / "results_bop.csv").write_text("scene_id,im_id\n")
    (tmp_path / ".0123abcd.partial").write_text("left by a killed run")
    (tmp_path / "old.png").write_bytes(b"annotated")
    assert remove_stale(tmp_path) == 4
    left = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*"))
    assert left == ["json", "json/mine.json", "old.png"]


def test_output_names_are_unique_and_fit_the_file_system(tmp_path):
    names = OutputNames(tmp_path)
    assert names.claim("json/a.png.json") == tmp_path / "json" / "a.png.json"
    assert names.claim("json/A.png.json") == tmp_path / "json" / "A.png~2.json"  # case-blind
    assert names.claim("json/a.png.json") == tmp_path / "json" / "a.png~3.json"
    assert names.claim("/abs/../x.png") == tmp_path / "abs" / "__" / "x.png"
    long = names.claim("d" * 300 + "/" + "x" * 251 + ".png.json")
    assert all(len(os.fsencode(part)) <= 255 for part in long.relative_to(tmp_path).parts)
    assert long.suffix == ".json" and long != names.claim("x" * 251 + ".png.json")
    long.parent.mkdir()
    long.write_text("{}")


def test_frame_ids_from_bop_layout_and_names():
    paths = [Path(p) for p in ("d/000002/rgb/000017.png", "x/000005/gray/000003.jpg")]
    assert list(assign_frame_ids(paths).values()) == [(2, 17), (5, 3)]
    plain = [Path(p) for p in ("photos/42.jpg", "photos/cat.jpg", "photos/7.png")]
    assert list(assign_frame_ids(plain).values()) == [(0, 42), (0, 43), (0, 7)]


def test_frame_ids_are_unique_across_folders_and_suffixes():
    paths = [Path(p) for p in ("a/000003.png", "a/000003.jpg", "a/3.tif", "b/000003.png")]
    ids = assign_frame_ids(paths)
    assert list(ids.values()) == [(0, 3), (0, 4), (0, 5), (1, 3)]
    mixed = [Path("bop/000002/rgb/000001.png"), Path("other/000001.png")]
    assert list(assign_frame_ids(mixed).values()) == [(2, 1), (3, 1)]  # after the BOP scenes
    clash = [Path("one/test/000001/rgb/000003.png"), Path("two/test/000001/rgb/000003.png")]
    with pytest.raises(FrameIdError, match="both scene 1 image 3"):
        assign_frame_ids(clash)
