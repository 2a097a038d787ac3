"""Raw model output -> detections with poses: decode, map to original pixels, NMS, PnP.

One image may come with several network passes (test-time augmentation: the image
shifted inside the letterbox); their candidates, mapped back to original pixels, are
fused by the same confidence-weighted NMS as the candidates of one pass.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from numbers import Integral

import numpy as np

from . import checks
from .contract import DEFAULT_IOU, DEFAULT_MAX_DETECTIONS, ModelSpec
from .decode import Candidates, decode, grid_tables
from .detection import Detection
from .direct import DEPTH_CHANNEL, decode_direct, direct_depth, with_depth
from .errors import OptionError
from .letterbox import Letterbox
from .nms import keypoint_boxes, weighted_nms
from .pnp import PnPSolver, Pose

#: How a detection's pose is made: ``pnp`` from its keypoints; ``direct`` from the direct
#: pose channels; ``fused``: PnP's rotation and image position with the direct depth.
POSE_MODES = ("pnp", "direct", "fused")
#: The pose mode of models with direct channels when none is asked for.
DEFAULT_DIRECT_POSE = "fused"

Timings = dict[str, float]  # stage -> ms


class PostProcessor:
    """The model-independent second half of the pipeline (needs no onnxruntime session).

    Args:
        spec: the model's metadata.
        conf: class-specific score threshold, in [0, 1]; None for the model's
            (``ModelSpec.default_conf``).
        iou: NMS IoU threshold on keypoint boxes, in [0, 1].
        pnp: the PnP solver.
        max_detections: at most this many detections per image (>= 1).
        max_per_class: at most this many detections of each class (the best); None for
            the model's (``ModelSpec.max_per_class``, no limit where it has none), 0 for no
            limit.
        pose: one of ``POSE_MODES``; None for ``pnp`` with keypoints-only models and
            ``DEFAULT_DIRECT_POSE`` with models that have direct channels.

    Bad values raise ``OptionError``. One instance may serve several threads at once.
    """

    def __init__(
        self,
        spec: ModelSpec,
        conf: float | None = None,
        iou: float = DEFAULT_IOU,
        pnp: PnPSolver | None = None,
        max_detections: int = DEFAULT_MAX_DETECTIONS,
        max_per_class: int | None = None,
        pose: str | None = None,
    ) -> None:
        self.spec = spec
        self.pose = _pose_mode(pose, spec)
        self.conf = checks.probability("conf", spec.default_conf if conf is None else conf)
        self.iou = checks.probability("iou", iou)
        self.pnp = pnp or PnPSolver()
        self.max_detections = checks.count("max_detections", max_detections)
        self.max_per_class = _per_class_limit(max_per_class, spec)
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
        candidates = Candidates.concatenate([self.candidates(*p) for p in passes])
        fused = weighted_nms(candidates, self.iou, self.max_detections, self.max_per_class)
        middle = time.perf_counter()
        detections = self._posed(fused, K)
        end = time.perf_counter()
        return detections, {"postprocess": 1e3 * (middle - start), "pnp": 1e3 * (end - middle)}

    def _posed(self, fused: Candidates, K: np.ndarray) -> list[Detection]:
        """A Detection with its pose for each fused candidate (keypoints in image px)."""
        detections = []
        boxes = keypoint_boxes(fused.keypoints)
        poses = self._poses(fused, K)
        rows = zip(fused.keypoints, boxes, fused.scores, fused.class_ids, poses, strict=True)
        for kp, box, score, class_id, pose in rows:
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

    def _poses(self, fused: Candidates, K: np.ndarray) -> list[Pose]:
        """The pose of each fused candidate, made as ``self.pose`` says."""
        pnp = []
        if self.pose != "direct":
            rows = zip(fused.keypoints, fused.class_ids, strict=True)
            pnp = [self._pnp(kp, class_id, K) for kp, class_id in rows]
        if self.pose == "pnp":
            return pnp
        centres_mm = np.asarray(self.spec.keypoints_3d, np.float64)[fused.class_ids, 0]
        R, t = decode_direct(fused.direct, fused.keypoints[:, 0], centres_mm, K)
        finite = np.isfinite(R).all(axis=(1, 2)) & np.isfinite(t).all(axis=1)
        direct = [Pose(*pose) for pose in zip(R, t, finite.tolist(), strict=True)]
        if self.pose == "direct":
            return direct
        depths = direct_depth(fused.direct, K)
        return [_fused(*row) for row in zip(pnp, direct, depths, centres_mm, strict=True)]

    def _pnp(self, keypoints: np.ndarray, class_id: int, K: np.ndarray) -> Pose:
        return self.pnp(self.spec.keypoints_3d[class_id], keypoints, K)

    def candidates(
        self, raw: np.ndarray, letterbox: Letterbox, conf: float | None = None
    ) -> Candidates:
        """One pass's candidates (before NMS) with keypoints in original image pixels,
        those scoring at least ``conf`` (None: the post-processor's threshold).

        The depth channel is made relative to the original image's focal length:
        log(z / f_input) + log(scale) = log(z / f_image).
        """
        conf = self.conf if conf is None else conf
        found = decode(raw, self.tables, conf, num_direct=self.spec.num_direct_channels)
        if found.direct.shape[1]:
            found.direct[:, DEPTH_CHANNEL] += np.log(float(np.mean(letterbox.scale_xy)))
        keypoints = letterbox.to_original(found.keypoints)
        return Candidates(keypoints, found.scores, found.class_ids, found.direct)


def _fused(pnp: Pose, direct: Pose, depth_mm: float, centre_mm: np.ndarray) -> Pose:
    """PnP's rotation and centre ray with the direct depth of the centre; either pose
    alone where the other failed. centre_mm: (3,) the keypoint-0 centre, model frame."""
    if not (pnp.ok and direct.ok):
        return pnp if pnp.ok else direct
    return Pose(pnp.R, with_depth(pnp.R, pnp.t, centre_mm, float(depth_mm)), True)


def _per_class_limit(max_per_class: int | None, spec: ModelSpec) -> int | None:
    """The limit on detections per class (None: none) that ``max_per_class`` asks for:
    None for the model's, 0 for none; OptionError for anything else but a count."""
    if max_per_class is None:
        return spec.max_per_class
    valid = isinstance(max_per_class, Integral) and not isinstance(max_per_class, bool)
    if not valid or max_per_class < 0:
        raise OptionError(
            f"max_per_class must be 0 (no limit) or an integer of at least 1, got {max_per_class!r}"
        )
    return int(max_per_class) or None


def _pose_mode(pose: str | None, spec: ModelSpec) -> str:
    """The pose mode to use; OptionError for an unknown one or one the model cannot do."""
    if pose is None:
        return "pnp" if spec.direct_pose is None else DEFAULT_DIRECT_POSE
    if pose not in POSE_MODES:
        raise OptionError(f"unknown pose mode {pose!r}; choose from {POSE_MODES}")
    if pose != "pnp" and spec.direct_pose is None:
        raise OptionError(
            f"pose mode {pose!r} needs a model with direct pose channels (format 2); this "
            "model has keypoints only: use pnp"
        )
    return pose
