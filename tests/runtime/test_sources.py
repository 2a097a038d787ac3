"""What a SOURCE names: images read, other files skipped, each real file once."""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest

from bislim6d.runtime.errors import ImageReadError
from bislim6d.runtime.sources import Source

IMAGE = np.zeros((24, 32, 3), np.uint8)


def image(path):
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), IMAGE)
    return path


def names(source):
    return [source.name_of(p) for p in source.files]


def test_non_images_are_skipped_with_a_reason(tmp_path):
    image(tmp_path / "a.png")
    (tmp_path / "README.txt").write_text("notes")
    (tmp_path / "clip.mp4").write_bytes(b"\x00" * 16)
    (tmp_path / "broken.png").write_bytes(b"garbage")  # an image by name: read, and fails
    (tmp_path / "no_suffix").write_bytes(cv2.imencode(".png", IMAGE)[1].tobytes())
    (tmp_path / ".hidden.png").write_bytes(b"")
    os.mkfifo(tmp_path / "pipe.png")  # never opened: reading it would block
    source = Source(tmp_path)
    assert names(source) == ["a.png", "broken.png", "no_suffix"]
    skipped = "\n".join(source.skipped)
    assert "README.txt: not an image" in skipped and "clip.mp4: a video" in skipped
    assert "pipe.png: not a regular file" in skipped and len(source.skipped) == 3
    items = {item.name: item for item in source}
    assert items["a.png"].image.shape == (24, 32, 3) and items["no_suffix"].error is None
    assert "broken.png: not a readable image" in items["broken.png"].error


def test_folders_without_images_are_one_error(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ImageReadError, match="folder has no files"):
        Source(tmp_path / "empty")
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "README.txt").write_text("x")
    with pytest.raises(ImageReadError, match=r"folder has no image files \(skipped .*README"):
        Source(tmp_path / "docs")
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(ImageReadError, match="fifo: not a regular file"):
        Source(tmp_path / "fifo")
    with pytest.raises(ImageReadError, match="no such file or folder"):
        Source(tmp_path / "missing.png")
    with pytest.raises(ImageReadError, match="File name too long"):
        Source(tmp_path / ("x" * 300))


def test_recursive_walk_survives_link_loops_and_reads_each_file_once(tmp_path):
    image(tmp_path / "a" / "1.png")
    image(tmp_path / "b" / "2.png")
    (tmp_path / "a" / "loop").symlink_to(tmp_path)  # a/loop/a/loop/... forever
    (tmp_path / "b" / "self").symlink_to(tmp_path / "b")
    (tmp_path / "b" / "again.png").symlink_to(tmp_path / "b" / "2.png")
    source = Source(tmp_path, recursive=True)
    assert names(source) == ["a/1.png", "b/2.png"]
    skipped = "\n".join(source.skipped)
    assert "a/loop: folder already read" in skipped and "b/self: folder already read" in skipped
    assert "again.png: same file as" in skipped
    with pytest.raises(ImageReadError, match=r"folder has no files \(2 sub-folders: pass --rec"):
        Source(tmp_path)  # without --recursive sub-folders are not read


def test_globs(tmp_path):
    image(tmp_path / "x" / "1.png")
    image(tmp_path / "x" / "y" / "2.png")
    image(tmp_path / "x" / "3.jpg")
    (tmp_path / "x" / "y" / "up").symlink_to(tmp_path / "x")
    flat = Source(str(tmp_path / "x" / "*.png"))
    assert names(flat) == ["1.png"]
    deep = Source(str(tmp_path / "x" / "**" / "*.png"), recursive=True)
    assert names(deep) == ["1.png", "y/2.png"]  # the loop through y/up is not followed
    assert any("up: folder already read" in line for line in deep.skipped)
    everything = Source(str(tmp_path / "**"), recursive=True)
    assert len(everything.files) == 3
    with pytest.raises(ImageReadError, match="no files match"):
        Source(str(tmp_path / "*.nothing"))


def test_pixel_cap_applies_to_folder_images(tmp_path):
    image(tmp_path / "a.png")
    (item,) = Source(tmp_path, max_pixels=100)
    assert "over the limit" in item.error


def test_videos_are_checked_before_any_work(tmp_path):
    video = tmp_path / "clip.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10, (32, 24))
    for _ in range(3):
        writer.write(IMAGE)
    writer.release()
    assert [item.frame_index for item in Source(video)] == [0, 1, 2]
    with pytest.raises(ImageReadError, match="32 x 24 px frames are over the limit"):
        Source(video, max_pixels=100)
    (tmp_path / "broken.mp4").write_bytes(b"not a video")
    with pytest.raises(ImageReadError, match="broken.mp4: cannot open this video"):
        Source(tmp_path / "broken.mp4")
