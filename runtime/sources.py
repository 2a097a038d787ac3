"""Inputs of ``predict``: an image file, a folder (optionally recursive), a glob or a video.

Iterating yields one ``SourceItem`` per image or video frame; an unreadable file yields an
item with ``error`` set instead of an image, so one bad file never stops a run.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .errors import ImageReadError
from .image import read_image, to_bgr8

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv")


@dataclass
class SourceItem:
    """One image to process.

    Attributes:
        name: display name (path relative to the source folder, or ``video#frame``).
        path: the file it came from.
        image: (h, w, 3) uint8 BGR, or None when ``error`` is set.
        frame_index: index within a video, None for image files.
        error: why the file could not be read, or None.
    """

    name: str
    path: Path
    image: np.ndarray | None
    frame_index: int | None = None
    error: str | None = None


def _hidden(relative: Path) -> bool:
    return any(part.startswith(".") for part in relative.parts)


def _is_glob(text: str) -> bool:
    return any(c in text for c in "*?[")


class Source:
    """The images named by a user's SOURCE argument.

    Args:
        source: image file, folder, glob pattern (quoted) or video file.
        recursive: descend into sub-folders of a folder.

    Raises:
        ImageReadError: one line when the source does not exist or holds no files.
    """

    def __init__(self, source: str | Path, recursive: bool = False) -> None:
        self.text = str(source)
        path = Path(source)
        self.root = path if path.is_dir() else path.parent
        self.video: Path | None = None
        if path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES:
            self.video, self.files = path, []
        elif path.is_file():
            self.files = [path]
        elif path.is_dir():
            pattern = "**/*" if recursive else "*"
            self.files = sorted(
                p for p in path.glob(pattern) if p.is_file() and not _hidden(p.relative_to(path))
            )
            if not self.files:
                raise ImageReadError(f"{path}: folder has no files")
        elif _is_glob(self.text):
            self.files = sorted(
                Path(p) for p in glob.glob(self.text, recursive=recursive) if Path(p).is_file()
            )
            if not self.files:
                raise ImageReadError(f"{self.text}: no files match this pattern")
            self.root = Path(os.path.commonpath([str(p.parent) for p in self.files]))
        else:
            raise ImageReadError(f"{path}: no such file or folder")

    @property
    def is_video(self) -> bool:
        return self.video is not None

    def __len__(self) -> int:
        if self.video is None:
            return len(self.files)
        capture = cv2.VideoCapture(str(self.video))
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if capture.isOpened() else 0
        capture.release()
        return max(count, 0)

    def __iter__(self) -> Iterator[SourceItem]:
        if self.video is not None:
            yield from self._frames(self.video)
            return
        for path in self.files:
            name = str(path.relative_to(self.root)) if path.is_relative_to(self.root) else str(path)
            try:
                yield SourceItem(name, path, read_image(path))
            except ImageReadError as exc:
                yield SourceItem(name, path, None, error=str(exc))

    def _frames(self, video: Path) -> Iterator[SourceItem]:
        capture = cv2.VideoCapture(str(video))
        if not capture.isOpened():
            raise ImageReadError(f"{video}: cannot open this video")
        try:
            index = 0
            while True:
                ok, frame = capture.read()
                if not ok:
                    break
                yield SourceItem(f"{video.name}#{index}", video, to_bgr8(frame), frame_index=index)
                index += 1
        finally:
            capture.release()
        if index == 0:
            raise ImageReadError(f"{video}: no readable frames in this video")

    def frame_rate(self) -> float:
        """Frames per second of a video source (30 when unknown)."""
        capture = cv2.VideoCapture(str(self.video))
        fps = capture.get(cv2.CAP_PROP_FPS) if capture.isOpened() else 0.0
        capture.release()
        return fps if fps and fps > 0 else 30.0
