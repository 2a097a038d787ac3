"""Raw model output -> detections with poses: decode, map to original pixels, NMS, PnP.

One image may come with several network passes (test-time augmentation: the image
shifted inside the letterbox); their candidates, mapped back to original pixels, are
fused by the same confidence-weighted NMS as the candidates of one pass.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence

import numpy as np

from . import checks
from .contract import DEFAULT_CONF, DEFAULT_IOU, DEFAULT_MAX_DETECTIONS, ModelSpec
from .decode import Candidates, decode, grid_tables
from .detection import Detection
from .letterbox import Letterbox
from .nms import keypoint_boxes, weighted_nms
from .pnp import PnPSolver

Timings = dict[str, float]  # stage -> ms


class PostProcessor:
    """The model-independent second half of the pipeline (needs no onnxruntime session).

    Args:
        spec: the model's metadata.
        conf: class-specific score threshold, in [0, 1].
        iou: NMS IoU threshold on keypoint boxes, in [0, 1].
        pnp: the PnP solver.
        max_detections: at most this many detections per image (>= 1).
        max_per_class: at most this many detections of each class (the best), None for
            no limit.

    Bad values raise ``OptionError``. One instance may serve several threads at once.
    """

    def __init__(
        self,
        spec: ModelSpec,
        conf: float = DEFAULT_CONF,
        iou: float = DEFAULT_IOU,
        pnp: PnPSolver | None = None,
        max_detections: int = DEFAULT_MAX_DETECTIONS,
        max_per_class: int | None = None,
    ) -> None:
        self.spec = spec
        self.conf = checks.probability("conf", conf)
        self.iou = checks.probability("iou", iou)
        self.pnp = pnp or PnPSolver()
        self.max_detections = checks.count("max_detections", max_detections)
        self.max_per_class = checks.optional_count("max_per_class", max_per_class)
        self.tables = grid_tables(spec)
        self._local = threading.local()

    @property
    def last_timings(self) -> Timings:
        """Timings (ms) of this thread's last call: ``postprocess`` (decode + NMS), ``pnp``."""
        return getattr(self._local, "timings", {})

    def __call__(self, raw: np.ndarray, letterbox: Letterbox, K: np.ndarray) -> list[Detection]:
        """Detections of one image from one network pass.

        Args:
            raw: (N, 19 + C) raw output for this image.
            letterbox: the mapping used to make this image's input.
            K: (3, 3) intrinsics of the original image.
        """
        return self.fuse([(raw, letterbox)], K)

    def fuse(
        self, passes: Sequence[tuple[np.ndarray, Letterbox]], K: np.ndarray
    ) -> list[Detection]:
        """Detections of one image from one or more passes, each a (raw (N, 19 + C), letterbox)."""
        detections, self._local.timings = self.timed(passes, K)
        return detections

    def timed(
        self, passes: Sequence[tuple[np.ndarray, Letterbox]], K: np.ndarray
    ) -> tuple[list[Detection], Timings]:
        """``fuse``'s detections and their timings (ms): ``postprocess``, ``pnp``."""
        start = time.perf_counter()
        candidates = Candidates.concatenate([self._candidates(*p) for p in passes])
        fused = weighted_nms(candidates, self.iou, self.max_detections, self.max_per_class)
        middle = time.perf_counter()
        detections = self._posed(fused, K)
        end = time.perf_counter()
        return detections, {"postprocess": 1e3 * (middle - start), "pnp": 1e3 * (end - middle)}

    def _posed(self, fused: Candidates, K: np.ndarray) -> list[Detection]:
        """A Detection with its PnP pose for each fused candidate (keypoints in image px)."""
        detections = []
        boxes = keypoint_boxes(fused.keypoints)
        rows = zip(fused.keypoints, boxes, fused.scores, fused.class_ids, strict=True)
        for kp, box, score, class_id in rows:
            pose = self.pnp(self.spec.keypoints_3d[class_id], kp, K)
            detections.append(
                Detection(
                    int(class_id),
                    int(self.spec.obj_ids[class_id]),
                    self.spec.class_names[class_id],
                    float(score),
                    kp,
                    pose.R,
                    pose.t,
                    box,
                    pose.ok,
                )  # fmt: skip
            )
        return detections

    def _candidates(self, raw: np.ndarray, letterbox: Letterbox) -> Candidates:
        """One pass's candidates with keypoints in original image pixels."""
        found = decode(raw, self.tables, self.conf)
        return Candidates(letterbox.to_original(found.keypoints), found.scores, found.class_ids)
