"""The bislim6d ONNX model contract: what a model file must be for the runtime to load it.

This module is the single source of truth; ``docs/model_format.md`` explains it in prose.

Input ``images``: float32 (B, 3, H, W), RGB, values in [0, 1] (uint8 / 255), the image
letterboxed into (H, W): scaled by ``min(H/h, W/w)`` keeping aspect ratio, centred, the
border filled with ``pad_value`` (grey 114 / 255 after scaling).

Output ``raw``: float32 (B, N, 19 + C), pre-activation head values of every predictor
of every scale. Predictors are ordered by scale (``strides`` in the given order), then
grid row, grid column, anchor. Per predictor, with (cx, cy) its grid cell, s its stride
and (aw, ah) its anchor size in strides (1, 1 without anchors):

* channels 0, 1: centroid  x = (2 sigmoid(r0) - 0.5 + cx) s,  y = (2 sigmoid(r1) - 0.5 + cy) s
* channels 2k, 2k+1 (k = 1..8): corner k  x = (r_2k aw + cx) s,  y = (r_2k+1 ah + cy) s
* channel 18: objectness confidence, sigmoid(r18)
* channels 19..19+C-1: per-class probability, sigmoid(r)

Keypoints are in letterboxed input pixels; the class-specific score is confidence times
class probability.

Metadata (ONNX ``metadata_props``, every value a JSON string): see ``ModelSpec``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np

from .errors import ModelFormatError
from .keypoints import KEYPOINT_ORDER, NUM_KEYPOINTS

FORMAT_VERSION = 1
INPUT_NAME = "images"
OUTPUT_NAME = "raw"
NUM_BOX_CHANNELS = 2 * NUM_KEYPOINTS + 1  # 18 keypoint coordinates + confidence
DEFAULT_PAD_VALUE = 114  # letterbox border, grey

_REQUIRED = (
    "bislim6d_format", "class_names", "obj_ids", "keypoints_3d", "diameters", "symmetric",
    "keypoint_order", "input_size", "strides",
)  # fmt: skip


@dataclass
class ModelSpec:
    """Everything the runtime needs to know about a model, read from its metadata.

    Attributes:
        class_names: C names.
        obj_ids: C BOP object ids.
        keypoints_3d: (C, 9, 3) mm, control points of each class in the model frame.
        diameters: (C,) mm.
        symmetric: C flags; True means ADD-S is the right metric.
        input_size: (H, W) px of the network input, multiples of the largest stride.
        strides: strides of the heads, in output order.
        anchors: per stride, A anchor sizes (w, h) in px; None for one anchor-free predictor.
        pad_value: letterbox border value (0..255, same on all channels).
        camera_matrix: (3, 3) default intrinsics, or None.
        training: free-form description of how the model was trained.
        keypoint_order: the text of ``keypoints.KEYPOINT_ORDER`` the model was trained with.
    """

    class_names: list[str]
    obj_ids: list[int]
    keypoints_3d: np.ndarray
    diameters: np.ndarray
    symmetric: list[bool]
    input_size: tuple[int, int]
    strides: list[int]
    anchors: list[list[tuple[float, float]]] | None = None
    pad_value: int = DEFAULT_PAD_VALUE
    camera_matrix: np.ndarray | None = None
    training: dict = field(default_factory=dict)
    keypoint_order: str = KEYPOINT_ORDER

    @property
    def num_classes(self) -> int:
        return len(self.class_names)

    @property
    def num_anchors(self) -> int:
        return 1 if self.anchors is None else len(self.anchors[0])

    @property
    def num_channels(self) -> int:
        """Values per predictor in ``raw``: 19 + C."""
        return NUM_BOX_CHANNELS + self.num_classes

    @property
    def num_predictors(self) -> int:
        """N, the number of rows of ``raw`` for one image."""
        H, W = self.input_size
        return sum((H // s) * (W // s) * self.num_anchors for s in self.strides)

    def to_metadata(self) -> dict[str, str]:
        """Metadata entries (key -> JSON string) to write into an ONNX model."""
        values = asdict(self)
        values["keypoints_3d"] = np.asarray(self.keypoints_3d).tolist()
        values["diameters"] = np.asarray(self.diameters).tolist()
        if self.camera_matrix is not None:
            values["camera_matrix"] = np.asarray(self.camera_matrix).tolist()
        values["bislim6d_format"] = FORMAT_VERSION
        return {k: json.dumps(v) for k, v in values.items()}

    @classmethod
    def from_metadata(cls, metadata: dict[str, str], source: str = "model") -> ModelSpec:
        """Parse and validate metadata; raise ModelFormatError naming what is wrong."""
        missing = [k for k in _REQUIRED if k not in metadata]
        if missing:
            raise ModelFormatError(
                f"{source}: not a bislim6d model, metadata lacks {', '.join(missing)}"
            )
        try:
            values = {k: json.loads(v) for k, v in metadata.items() if k in _FIELDS}
        except json.JSONDecodeError as exc:
            raise ModelFormatError(f"{source}: metadata is not valid JSON ({exc})") from None
        version = json.loads(metadata["bislim6d_format"])
        if version != FORMAT_VERSION:
            raise ModelFormatError(
                f"{source}: model format {version}, this runtime reads {FORMAT_VERSION}"
            )
        spec = cls(**values)
        spec.keypoints_3d = np.asarray(spec.keypoints_3d, np.float64)
        spec.diameters = np.asarray(spec.diameters, np.float64)
        spec.input_size = tuple(int(v) for v in spec.input_size)
        if spec.camera_matrix is not None:
            spec.camera_matrix = np.asarray(spec.camera_matrix, np.float64)
        spec.validate(source)
        return spec

    def validate(self, source: str = "model") -> None:
        """Check internal consistency; raise ModelFormatError with the first problem."""
        C = self.num_classes
        problems = []
        if C == 0:
            problems.append("no classes")
        if len(self.obj_ids) != C or len(self.symmetric) != C or len(self.diameters) != C:
            problems.append("class_names, obj_ids, diameters and symmetric differ in length")
        if self.keypoints_3d.shape != (C, NUM_KEYPOINTS, 3):
            problems.append(f"keypoints_3d has shape {self.keypoints_3d.shape}, want ({C}, 9, 3)")
        if self.keypoint_order != KEYPOINT_ORDER:
            problems.append(f"keypoint order {self.keypoint_order!r} is not {KEYPOINT_ORDER!r}")
        if any(v % max(self.strides) for v in self.input_size):
            problems.append(f"input size {self.input_size} not a multiple of {max(self.strides)}")
        if self.anchors is not None and len(self.anchors) != len(self.strides):
            problems.append("anchors must list one set per stride")
        if self.camera_matrix is not None and self.camera_matrix.shape != (3, 3):
            problems.append("camera_matrix must be 3x3")
        if problems:
            raise ModelFormatError(f"{source}: invalid bislim6d metadata: {'; '.join(problems)}")


_FIELDS = set(ModelSpec.__dataclass_fields__)
