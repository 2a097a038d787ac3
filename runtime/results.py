"""Writing a run's files: atomic writes, the BOP results CSV, per-image JSON, video.

Every file is written atomically: to a short hidden temporary name in the same folder
(``.XXXXXXXX.partial``), then renamed; the temporary file is removed on any failure or
interruption. ``results_bop.csv`` grows while the run goes: each image's rows are
appended and flushed to ``results_bop.csv.partial``, which is renamed when the run ends
(normally, on failure or on a signal), so an interrupted run keeps every finished image.
Any OS error while writing becomes one ``OutputWriteError`` naming the file.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import secrets
from pathlib import Path

import cv2
import numpy as np

from .detection import Detection
from .display import shown
from .errors import Bislim6dError

BOP_CSV_HEADER = "scene_id,im_id,obj_id,score,R,t,time"
#: Suffix of the file a run appends its BOP results to until the run ends.
IN_PROGRESS_SUFFIX = ".partial"


class OutputWriteError(Bislim6dError):
    """An output file or folder that could not be written (read-only, disk full, ...)."""


def write_error(path: Path, exc: OSError) -> OutputWriteError:
    """The one-line error for an OS error while writing ``path``."""
    return OutputWriteError(f"{shown(path)}: cannot write ({exc.strerror or exc})")


def make_folder(folder: Path) -> None:
    """``mkdir -p``; OutputWriteError naming the folder when it cannot be made."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        reason = exc.strerror or exc
        raise OutputWriteError(f"{shown(folder)}: cannot create this folder ({reason})") from None


def _temporary(path: Path, suffix: str = "") -> tuple[int, Path]:
    """A new file beside ``path`` under a short hidden name: (descriptor, its path)."""
    make_folder(path.parent)
    for _ in range(100):
        tmp = path.with_name(f".{secrets.token_hex(4)}{IN_PROGRESS_SUFFIX}{suffix}")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
        except OSError as exc:
            raise write_error(path, exc) from None
    raise OutputWriteError(f"{shown(path)}: no free temporary name beside it")


def _remove(path: Path) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write a file atomically (temporary name, then rename); OutputWriteError on failure."""
    fd, tmp = _temporary(path)
    try:
        with os.fdopen(fd, "wb") as file:
            file.write(data)
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise write_error(path, exc) from None
    except BaseException:
        _remove(tmp)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write a UTF-8 text file atomically."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_image_atomic(path: Path, image: np.ndarray) -> None:
    """Encode by the file's suffix and write atomically."""
    try:
        ok, data = cv2.imencode(path.suffix or ".png", image)
    except cv2.error:
        ok = False
    if not ok:
        raise OutputWriteError(f"{shown(path)}: could not encode the image")
    write_bytes_atomic(path, data.tobytes())


def check_writable(folder: Path) -> None:
    """Make ``folder`` if needed and create and remove a file in it, so that a run that
    could not write its results fails before doing any work (OutputWriteError)."""
    fd, tmp = _temporary(folder / "probe")
    os.close(fd)
    _remove(tmp)


def check_writable_file(path: Path) -> None:
    """OutputWriteError now when ``path`` could not be written later (a folder, or in a
    folder that cannot be made or written)."""
    if path.is_dir():
        raise OutputWriteError(f"{shown(path)}: is a folder, expected a file name")
    check_writable(path.parent)


def bop_csv_rows(
    scene_id: int, im_id: int, detections: list[Detection], seconds: float
) -> list[str]:
    """BOP results lines (posed detections only): R row-major and t (mm) space-separated."""
    rows = []
    for det in detections:
        if not det.pose_ok:
            continue
        R = " ".join(f"{v:.8f}" for v in det.R.ravel())
        t = " ".join(f"{v:.4f}" for v in det.t.ravel())
        rows.append(f"{scene_id},{im_id},{det.obj_id},{det.score:.6f},{R},{t},{seconds:.6f}")
    return rows


class BopResultsFile:
    """``results_bop.csv`` written as a run goes.

    Rows are appended to ``PATH.partial`` one image at a time, each image's rows in one
    write, flushed to the OS; ``close`` renames it to PATH. A failed write is cut back to
    the last whole image, so the file always holds the header and whole images.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.partial = path.with_name(path.name + IN_PROGRESS_SUFFIX)
        try:
            self.file = open(self.partial, "wb", buffering=0)  # noqa: SIM115 (closed in close)
        except OSError as exc:
            raise write_error(self.partial, exc) from None
        self.size = 0
        self.append([BOP_CSV_HEADER])

    def append(self, rows: list[str]) -> None:
        """Append lines (one image's rows) in one write; OutputWriteError on failure."""
        if not rows:
            return
        data = "".join(row + "\n" for row in rows).encode()
        try:
            written = self.file.write(data)
            if written != len(data):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # a short write
        except OSError as exc:
            with contextlib.suppress(OSError):
                self.file.truncate(self.size)
                self.file.seek(self.size)
            raise write_error(self.path, exc) from None
        self.size += len(data)

    def close(self) -> None:
        """Finish the file: sync it and rename it to its final name."""
        if self.file.closed:
            return
        try:
            os.fsync(self.file.fileno())
            self.file.close()
            os.replace(self.partial, self.path)
        except OSError as exc:
            self.file.close()
            raise write_error(self.path, exc) from None


def image_json(
    name: str, scene_id: int, im_id: int, K: np.ndarray, detections: list[Detection], timings: dict
) -> str:
    """The per-image JSON document."""
    document = {
        "image": name,
        "scene_id": scene_id,
        "im_id": im_id,
        "camera_K": np.asarray(K).tolist(),
        "timings_ms": {k: round(v, 4) for k, v in timings.items()},
        "detections": [d.to_json() for d in detections],
    }
    return json.dumps(document, indent=1)


class VideoOutput:
    """An annotated video written to a temporary file and renamed on ``close``."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path, self.fps = path, fps
        fd, self.tmp = _temporary(path, path.suffix)
        os.close(fd)
        self.writer: cv2.VideoWriter | None = None

    def write(self, frame: np.ndarray) -> None:
        """Append one (h, w, 3) BGR frame (the first one fixes the video's size)."""
        if self.writer is None:
            fourcc = cv2.VideoWriter_fourcc(*"mp4v")
            self.writer = cv2.VideoWriter(
                str(self.tmp), fourcc, self.fps, (frame.shape[1], frame.shape[0])
            )
            if not self.writer.isOpened():
                raise OutputWriteError(f"{shown(self.path)}: cannot open a video writer")
        self.writer.write(frame)

    def close(self) -> None:
        """Finish the video (renamed to its name), or remove it when no frame was written."""
        writer, self.writer = self.writer, None
        if writer is None:
            _remove(self.tmp)
            return
        writer.release()
        try:
            os.replace(self.tmp, self.path)
        except OSError as exc:
            _remove(self.tmp)
            raise write_error(self.path, exc) from None
