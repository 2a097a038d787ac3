"""Raw model output -> detections with poses: decode, map to original pixels, NMS, PnP.

One image may come with several network passes (test-time augmentation: the image
shifted inside the letterbox); their candidates, mapped back to original pixels, are
fused by the same confidence-weighted NMS as the candidates of one pass.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from .contract import ModelSpec
from .decode import Candidates, decode, grid_tables
from .detection import Detection
from .letterbox import Letterbox
from .nms import keypoint_boxes, weighted_nms
from .pnp import PnPSolver


class PostProcessor:
    """The model-independent second half of the pipeline (needs no onnxruntime session).

    Args:
        spec: the model's metadata.
        conf: class-specific score threshold.
        iou: NMS IoU threshold on keypoint boxes.
        pnp: the PnP solver.
        max_detections: at most this many detections per image.
    """

    def __init__(
        self,
        spec: ModelSpec,
        conf: float = 0.25,
        iou: float = 0.45,
        pnp: PnPSolver | None = None,
        max_detections: int = 100,
    ) -> None:
        self.spec = spec
        self.conf = conf
        self.iou = iou
        self.pnp = pnp or PnPSolver()
        self.max_detections = max_detections
        self.tables = grid_tables(spec)
        self.last_timings: dict[str, float] = {}

    def __call__(self, raw: np.ndarray, letterbox: Letterbox, K: np.ndarray) -> list[Detection]:
        """Detections of one image from one network pass.

        Args:
            raw: (N, 19 + C) raw output for this image.
            letterbox: the mapping used to make this image's input.
            K: (3, 3) intrinsics of the original image.

        Sets ``last_timings`` (ms): ``postprocess`` (decode + mapping + NMS), ``pnp``.
        """
        return self.fuse([(raw, letterbox)], K)

    def fuse(
        self, passes: Sequence[tuple[np.ndarray, Letterbox]], K: np.ndarray
    ) -> list[Detection]:
        """Detections of one image from one or more passes, each a (raw (N, 19 + C), letterbox).

        Sets ``last_timings`` like ``__call__``.
        """
        start = time.perf_counter()
        candidates = Candidates.concatenate([self._candidates(*p) for p in passes])
        fused = weighted_nms(candidates, self.iou, self.max_detections)
        boxes = keypoint_boxes(fused.keypoints)
        middle = time.perf_counter()
        detections = []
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
        end = time.perf_counter()
        self.last_timings = {"postprocess": 1e3 * (middle - start), "pnp": 1e3 * (end - middle)}
        return detections

    def _candidates(self, raw: np.ndarray, letterbox: Letterbox) -> Candidates:
        """One pass's candidates with keypoints in original image pixels."""
        found = decode(raw, self.tables, self.conf)
        return Candidates(letterbox.to_original(found.keypoints), found.scores, found.class_ids)
