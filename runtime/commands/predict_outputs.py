"""What a predict run writes into its folder, one image at a time.

Output names keep each image's path relative to the source folder and its full file
name, so no two inputs share an output:

* ``json/REL/NAME.EXT.json``: the per-image JSON document (``json/a.png.json`` and
  ``json/a.jpg.json`` for ``a.png`` and ``a.jpg``; ``json/VIDEO_FRAME.json`` for frames,
  e.g. ``json/clip_000003.json``);
* ``REL/NAME.EXT``: the annotated image, in the source's format when OpenCV writes it
  (PNG, JPEG, BMP, TIFF, WebP, PPM), else as ``REL/NAME.EXT.png``; ``VIDEO.mp4`` for a video;
* ``results_bop.csv``: appended per image as the run goes (``results.BopResultsFile``).

Names that would still meet (equal but for case) get ``~2``, ``~3``; names too long for
the file system are shortened with a hash (``outputs.OutputNames``).
"""

from __future__ import annotations

import contextlib
from pathlib import Path, PurePath

import numpy as np

from ..contract import ModelSpec
from ..detection import Detection
from ..draw import draw_detections
from ..outputs import JSON_FOLDER, RESULTS_CSV, OutputNames
from ..results import (
    BopResultsFile,
    VideoOutput,
    bop_csv_rows,
    image_json,
    write_image_atomic,
    write_text_atomic,
)  # fmt: skip
from ..sources import SourceItem

#: Suffixes under which annotated images keep their source's format.
WRITTEN_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".jpe", ".bmp", ".dib", ".tif", ".tiff",
                              ".webp", ".ppm"})  # fmt: skip


def annotated_name(name: str) -> PurePath:
    """Relative path of an image's annotated copy: its own name, ``.png`` appended when
    OpenCV does not write its format."""
    path = PurePath(name)
    return path if path.suffix.lower() in WRITTEN_SUFFIXES else PurePath(f"{name}.png")


class PredictOutputs:
    """The files of one predict run.

    Args:
        folder: the run folder (made and checked writable).
        spec: the model (for the length of the drawn axes).
        save_images: write annotated images (or the video).
        frame_ids: (scene_id, im_id) per image file; video frames get (0, frame index).
        video: name of the annotated video for a video source, else None.
        fps: frame rate of that video.
    """

    def __init__(
        self,
        folder: Path,
        spec: ModelSpec,
        save_images: bool,
        frame_ids: dict[Path, tuple[int, int]],
        video: str | None = None,
        fps: float = 30.0,
    ) -> None:
        self.folder, self.save_images, self.frame_ids = folder, save_images, frame_ids
        spans = np.ptp(spec.keypoints_3d[:, 1:], axis=1)  # (C, 3) box edge lengths
        self.axis_lengths = 0.5 * spans.min(axis=1)
        self.names = OutputNames(folder)
        self.csv = BopResultsFile(self.names.claim(RESULTS_CSV))
        self.video = None
        if video is not None and save_images:
            self.video = VideoOutput(self.names.claim(video), fps)

    def _names(self, item: SourceItem) -> tuple[tuple[int, int], Path, Path | None]:
        """(scene_id, im_id), JSON path and annotated image path (None for a video frame)."""
        if item.frame_index is not None:
            json_name = f"{item.path.stem}_{item.frame_index:06d}.json"
            return (0, item.frame_index), self.names.claim(PurePath(JSON_FOLDER, json_name)), None
        json_path = self.names.claim(PurePath(JSON_FOLDER, f"{item.name}.json"))
        image_path = self.names.claim(annotated_name(item.name)) if self.save_images else None
        return self.frame_ids[item.path], json_path, image_path

    def write(
        self,
        item: SourceItem,
        K: np.ndarray,
        detections: list[Detection],
        seconds: float,
        timings: dict[str, float],
    ) -> None:
        """Write one image's results: CSV rows, JSON document, annotated image or frame.

        Args:
            item: the image (``item.image`` (h, w, 3) uint8 BGR).
            K: (3, 3) intrinsics used for it.
            detections: what the estimator found.
            seconds: the estimator's wall time for this image (the CSV's time column).
            timings: ms per stage.

        Raises:
            OutputWriteError: naming the file that could not be written.
        """
        (scene_id, im_id), json_path, image_path = self._names(item)
        document = image_json(item.name, scene_id, im_id, K, detections, timings)
        write_text_atomic(json_path, document)
        if self.save_images:
            annotated = draw_detections(item.image, detections, K, self.axis_lengths)
            if self.video is not None:
                self.video.write(annotated)
            elif image_path is not None:
                write_image_atomic(image_path, annotated)
        self.csv.append(bop_csv_rows(scene_id, im_id, detections, seconds))

    def close(self) -> None:
        """Finish the video and the results CSV (renamed to their final names)."""
        try:
            if self.video is not None:
                self.video.close()
        finally:
            self.csv.close()

    def close_quietly(self) -> None:
        """``close`` when the run is already failing: keep what can be kept, raise nothing."""
        with contextlib.suppress(Exception):
            self.close()
