"""Inputs of ``predict``: an image file, a folder (optionally recursive), a glob or a video.

Iterating yields one ``SourceItem`` per image or video frame; an unreadable file yields an
item with ``error`` set instead of an image, so one bad file never stops a run. Entries of
a folder or glob that are not images (by suffix, else by their first bytes) are listed
in ``Source.skipped`` and not read.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .display import shown
from .errors import ImageReadError
from .files import Listing, has_magic, list_folder, list_glob
from .image import DEFAULT_MAX_PIXELS, IMAGE_SUFFIXES, read_image, to_bgr8
from .image_header import HEAD_BYTES, image_format

VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv")


#: FFmpeg's log level while OpenCV reads videos (-8: AV_LOG_QUIET). Its own lines
#: ("moov atom not found") would precede the one error that names the file; set
#: OPENCV_FFMPEG_LOGLEVEL yourself to see them.
FFMPEG_LOG_LEVEL = "-8"


def open_capture(video: Path) -> cv2.VideoCapture:
    """``cv2.VideoCapture`` of ``video``, FFmpeg's own logging off unless the user's
    environment sets OPENCV_FFMPEG_LOGLEVEL."""
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", FFMPEG_LOG_LEVEL)
    return cv2.VideoCapture(str(video))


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


def _classify(path: Path) -> str | None:
    """None when a folder or glob entry is read as an image, else why it is skipped.

    Files with an image suffix are inputs (a broken one is reported as failed); other
    regular files are inputs only when their first bytes are an image signature.
    """
    suffix = path.suffix.lower()
    if suffix in VIDEO_SUFFIXES:
        return "a video (pass it alone as SOURCE)"
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        return None if suffix in IMAGE_SUFFIXES else f"cannot be read ({exc.strerror})"
    if not stat.S_ISREG(mode):
        return "not a regular file"
    if suffix in IMAGE_SUFFIXES:
        return None
    try:
        with open(path, "rb") as file:
            head = file.read(HEAD_BYTES)
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    return None if image_format(head) else "not an image"


def _single_file(path: Path) -> bool:
    """Whether SOURCE names one file (False for a folder); ImageReadError if neither."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return False
    except OSError as exc:
        raise ImageReadError(f"{shown(path)}: cannot read ({exc.strerror})") from None
    if stat.S_ISDIR(mode):
        return False
    if not stat.S_ISREG(mode):
        raise ImageReadError(f"{shown(path)}: not a regular file")
    return True


def _listed(folder: Path, recursive: bool) -> Listing:
    """``list_folder``; ImageReadError when the folder itself cannot be listed."""
    try:
        return list_folder(folder, recursive)
    except OSError as exc:
        raise ImageReadError(f"{shown(folder)}: cannot list this folder ({exc.strerror})") from None


class Source:
    """The images named by a user's SOURCE argument.

    Args:
        source: image file, folder, glob pattern (quoted) or video file.
        recursive: descend into sub-folders of a folder, and let ``**`` in a glob span
            folders.
        max_pixels: refuse images (and videos) above this many pixels, unread.

    Attributes:
        files: the image files to read, sorted, each real file once.
        skipped: ``"NAME: reason"`` for folder or glob entries that are not read (other
            files, videos, repeated files, link loops).
        root: the folder that names are relative to.
        single: whether SOURCE named one file (an image or a video), not a folder or glob.

    Raises:
        ImageReadError: one line when the source does not exist or holds no images.
    """

    def __init__(
        self, source: str | Path, recursive: bool = False, max_pixels: int = DEFAULT_MAX_PIXELS
    ) -> None:
        self.text, self.max_pixels = str(source), max_pixels
        path = Path(source)
        self.root, self.video, self.files, self.skipped = path.parent, None, [], []
        self.single = single = _single_file(path)
        if single and path.suffix.lower() in VIDEO_SUFFIXES:
            self.video = path
            self._open_video(path).release()  # unreadable or too large: say so before any work
        elif single:
            self.files = [path]
        elif path.is_dir():
            self.root = path
            self._select(
                _listed(path, recursive), lambda k: f"{shown(path)}: folder has no {k}files"
            )
        elif has_magic(self.text):
            listing = list_glob(self.text, recursive)
            self._select(listing, lambda kind: f"{shown(self.text)}: no {kind}files match")
            self.root = Path(os.path.commonpath([str(p.parent) for p in self.files]))
        else:
            raise ImageReadError(f"{shown(path)}: no such file or folder")

    def _select(self, listing: Listing, nothing: Callable[[str], str]) -> None:
        """Keep a listing's images, the rest goes to ``skipped``; ImageReadError when it
        has no images (``nothing("")`` or ``nothing("image ")`` says so)."""
        self.skipped = list(listing.skipped)
        for path in listing.files:
            reason = _classify(path)
            if reason is None:
                self.files.append(path)
            else:
                self.skipped.append(f"{shown(path)}: {reason}")
        if not listing.files:
            hint = f" ({listing.folders_left} sub-folders: pass --recursive)"
            raise ImageReadError(nothing("") + (hint if listing.folders_left else ""))
        if not self.files:
            raise ImageReadError(f"{nothing('image ')} (skipped {self.skipped[0]}, ...)")

    @property
    def is_video(self) -> bool:
        return self.video is not None

    def __len__(self) -> int:
        if self.video is None:
            return len(self.files)
        capture = open_capture(self.video)
        count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) if capture.isOpened() else 0
        capture.release()
        return max(count, 0)

    def __iter__(self) -> Iterator[SourceItem]:
        if self.video is not None:
            yield from self._frames(self.video)
            return
        for path in self.files:
            name = self.name_of(path)
            try:
                yield SourceItem(name, path, read_image(path, self.max_pixels))
            except ImageReadError as exc:
                yield SourceItem(name, path, None, error=str(exc))

    def name_of(self, path: Path) -> str:
        """An image's name: its path relative to ``root`` (the path itself outside it)."""
        return str(path.relative_to(self.root)) if path.is_relative_to(self.root) else str(path)

    def _open_video(self, video: Path) -> cv2.VideoCapture:
        """An opened capture whose frames are within the pixel cap; ImageReadError if not."""
        capture = open_capture(video)
        if not capture.isOpened():
            raise ImageReadError(f"{shown(video)}: cannot open this video")
        width = capture.get(cv2.CAP_PROP_FRAME_WIDTH)
        height = capture.get(cv2.CAP_PROP_FRAME_HEIGHT)
        if width * height > self.max_pixels:
            capture.release()
            raise ImageReadError(
                f"{shown(video)}: {width:.0f} x {height:.0f} px frames are over the limit of "
                f"{self.max_pixels / 1e6:g} MP (--max-pixels)"
            )
        return capture

    def _frames(self, video: Path) -> Iterator[SourceItem]:
        capture = self._open_video(video)
        index = 0
        try:
            while True:
                try:
                    ok, frame = capture.read()
                except cv2.error:  # a damaged stream ends the video
                    ok = False
                if not ok:
                    break
                yield SourceItem(f"{video.name}#{index}", video, to_bgr8(frame), frame_index=index)
                index += 1
        finally:
            capture.release()
        if index == 0:
            raise ImageReadError(f"{shown(video)}: no readable frames in this video")

    def frame_rate(self) -> float:
        """Frames per second of a video source (30 when unknown)."""
        capture = open_capture(self.video)
        fps = capture.get(cv2.CAP_PROP_FPS) if capture.isOpened() else 0.0
        capture.release()
        return fps if fps and fps > 0 else 30.0
