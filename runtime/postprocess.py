"""Raw model output -> detections with poses: decode, NMS, map to original pixels, PnP."""

from __future__ import annotations

import time

import numpy as np

from .contract import ModelSpec
from .decode import decode, grid_tables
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
        """Detections of one image.

        Args:
            raw: (N, 19 + C) raw output for this image.
            letterbox: the mapping used to make this image's input.
            K: (3, 3) intrinsics of the original image.

        Sets ``last_timings`` (ms): ``postprocess`` (decode + NMS + mapping), ``pnp``.
        """
        start = time.perf_counter()
        fused = weighted_nms(decode(raw, self.tables, self.conf), self.iou, self.max_detections)
        keypoints = letterbox.to_original(fused.keypoints)
        boxes = keypoint_boxes(keypoints)
        middle = time.perf_counter()
        detections = []
        rows = zip(keypoints, boxes, fused.scores, fused.class_ids, strict=True)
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
