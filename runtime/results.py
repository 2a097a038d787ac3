"""Writing ``predict``'s outputs: run folders, per-image JSON, BOP results CSV, images, video.

Every file is written atomically (to a temporary name in the same folder, then renamed).
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from .detection import Detection
from .errors import Bislim6dError

BOP_CSV_HEADER = "scene_id,im_id,obj_id,score,R,t,time"


class OutputExistsError(Bislim6dError):
    """An output folder that already holds files."""


def next_run_dir(project: Path, name: str = "exp") -> Path:
    """``project/name``, or ``name2``, ``name3``, ... : the first that is absent or empty."""
    for n in range(1, 100000):
        candidate = project / (name if n == 1 else f"{name}{n}")
        if not candidate.exists() or (candidate.is_dir() and not any(candidate.iterdir())):
            return candidate
    raise OutputExistsError(f"{project}: no free run folder name")


def prepare_output_dir(
    out: Path | None, exist_ok: bool, project: Path = Path("runs/predict")
) -> Path:
    """Create the output folder: ``out``, or the next free run folder under ``project``.

    An ``out`` that already holds files is refused unless ``exist_ok``.
    """
    folder = next_run_dir(project) if out is None else Path(out)
    if folder.exists() and not folder.is_dir():
        raise OutputExistsError(f"{folder}: exists and is not a folder")
    if folder.is_dir() and any(folder.iterdir()) and not exist_ok:
        raise OutputExistsError(
            f"{folder}: output folder is not empty; choose another --out or pass --exist-ok"
        )
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _temporary(path: Path) -> Path:
    return path.with_name(f".{path.stem}.partial{path.suffix}")


def write_text_atomic(path: Path, text: str) -> None:
    """Write a text file atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary(path)
    tmp.write_text(text)
    tmp.replace(path)


def write_image_atomic(path: Path, image: np.ndarray) -> None:
    """Encode by the file's suffix and write atomically."""
    ok, data = cv2.imencode(path.suffix or ".png", image)
    if not ok:
        raise Bislim6dError(f"{path}: could not encode the image")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _temporary(path)
    tmp.write_bytes(data.tobytes())
    tmp.replace(path)


def frame_ids(path: Path, fallback_im_id: int) -> tuple[int, int]:
    """(scene_id, im_id) of an image.

    BOP layout ``.../SCENE/rgb/IMAGE.ext`` (or ``gray/``): both from the path. Otherwise
    scene 0 and the file name when it is a number, else ``fallback_im_id``.
    """
    stem, parent = path.stem, path.parent
    if stem.isdigit() and parent.name in ("rgb", "gray") and parent.parent.name.isdigit():
        return int(parent.parent.name), int(stem)
    return 0, int(stem) if stem.isdigit() else fallback_im_id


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
        self.tmp = _temporary(path)
        self.writer: cv2.VideoWriter | None = None

    def write(self, frame: np.ndarray) -> None:
        if self.writer is None:
            fourcc = cv2.VideoWriter_fourcc(*"mp4v")
            self.writer = cv2.VideoWriter(
                str(self.tmp), fourcc, self.fps, (frame.shape[1], frame.shape[0])
            )
            if not self.writer.isOpened():
                raise Bislim6dError(f"{self.path}: cannot open a video writer")
        self.writer.write(frame)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.tmp.replace(self.path)
