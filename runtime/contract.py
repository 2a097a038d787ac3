"""The bislim6d ONNX model contract: what a model file must be for the runtime to load it.

This module is the single source of truth for both halves (the runtime and the torch
side import it); ``docs/model_format.md`` explains it in prose.

Input ``images``: float32 (B, 3, H, W), RGB, values in [0, 1] (uint8 / 255), the image
letterboxed into (H, W): scaled by ``min(H/h, W/w)`` keeping aspect ratio, centred, the
border filled with ``pad_value`` (grey 114 / 255 after scaling); ``letterbox.input_tensor``
is the one implementation of the scaling.

Output ``raw``: float32 (B, N, 19 + C), pre-activation head values of every predictor
of every scale. Predictors are ordered by scale (``strides`` in the given order), then
grid row, grid column, anchor. Per predictor, with (cx, cy) its grid cell (cx the column,
cy the row), s its stride and (aw, ah) its anchor size in strides (1, 1 without anchors):

* channels 0, 1: centroid  x = (2 sigmoid(r0) - 0.5 + cx) s,  y = (2 sigmoid(r1) - 0.5 + cy) s
* channels 2k, 2k+1 (k = 1..8): corner k  x = (r_2k aw + cx) s,  y = (r_2k+1 ah + cy) s
* channel 18 (``CONF_CHANNEL``): objectness confidence, sigmoid(r18)
* channels 19..19+C-1 (from ``CLASS_CHANNEL``): per-class probability, sigmoid(r)

* format 2, with ``direct_pose`` set: 7 more channels after the classes
  (from ``direct_channel(C)``): 6 for the first two columns of the allocentric rotation
  (``direct.py``) and 1 for log(z / f), z the depth (mm) of the keypoint-0 centre and f
  the focal length in input pixels.

Keypoints are in letterboxed input pixels; the score of a predictor is
``sigmoid(r18) * max_c sigmoid(r_19+c)`` for its best class c. A predictor with any
non-finite value is no candidate.

Metadata (ONNX ``metadata_props``, every value a JSON string): see ``ModelSpec``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np

from .camera import camera_problem
from .direct import NUM_DIRECT_CHANNELS
from .errors import ModelFormatError
from .jsonio import parse_json
from .keypoints import KEYPOINT_ORDER, NUM_KEYPOINTS
from .metadata import FIELDS, FieldError, parse_field, short_json

FORMAT_VERSIONS = (1, 2)  # what this runtime reads: 1 keypoints only, 2 with direct channels
INPUT_NAME = "images"
OUTPUT_NAME = "raw"
NUM_KEYPOINT_CHANNELS = 2 * NUM_KEYPOINTS  # channels 0..17: x, y of the 9 keypoints
CONF_CHANNEL = NUM_KEYPOINT_CHANNELS  # 18: objectness
CLASS_CHANNEL = CONF_CHANNEL + 1  # 19: the first class channel
NUM_BOX_CHANNELS = CLASS_CHANNEL  # 19 channels before the C class channels
DEFAULT_PAD_VALUE = 114  # letterbox border, grey
#: The direct pose encoding of ``direct.py``, the value of the ``direct_pose`` field.
DIRECT_POSE = "allocentric-6d+log-depth"
#: ``direct_pose`` encodings: name -> channels after the class channels.
DIRECT_POSE_CHANNELS = {DIRECT_POSE: NUM_DIRECT_CHANNELS}

#: Post-processing defaults of every entry point (CLI, ``PoseEstimator``, benchmark).
DEFAULT_CONF = 0.25  # class-specific score threshold
DEFAULT_IOU = 0.45  # NMS IoU threshold on keypoint boxes
DEFAULT_MAX_DETECTIONS = 100  # per image
#: Refinements a model may recommend in its metadata (``refine``; see ``estimator``).
STORED_REFINEMENTS = ("lm", "region")

MAX_INPUT_SIDE = 16384  # px; larger inputs (and anchors) are refused
MAX_MODEL_MM = 1e6  # largest |keypoints_3d| and diameter accepted (1 km)
MAX_PREDICTORS = 5_000_000  # rows of ``raw``; more would not fit the runtime's tables

_REQUIRED = (
    "bislim6d_format", "class_names", "obj_ids", "keypoints_3d", "diameters", "symmetric",
    "keypoint_order", "input_size", "strides",
)  # fmt: skip


@dataclass
class ModelSpec:
    """Everything the runtime needs to know about a model, read from its metadata.

    Attributes:
        class_names: C names.
        obj_ids: C distinct BOP object ids (integers >= 0).
        keypoints_3d: (C, 9, 3) mm, control points of each class in the model frame.
        diameters: (C,) mm, positive.
        symmetric: C flags; True means ADD-S is the right metric.
        input_size: (H, W) px of the network input, multiples of every stride.
        strides: strides of the heads, in output order.
        anchors: per stride, the same number A of anchor sizes (w, h) px; None for one
            anchor-free predictor per cell.
        pad_value: letterbox border value (0..255, same on all channels).
        camera_matrix: (3, 3) default intrinsics, or None.
        training: free-form description of how the model was trained.
        keypoint_order: the text of ``keypoints.KEYPOINT_ORDER`` the model was trained with.
        direct_pose: the encoding of the direct pose channels (a key of
            ``DIRECT_POSE_CHANNELS``, format 2), or None for a keypoints-only model.
        conf_threshold: the score threshold the model recommends (chosen for it, e.g. on
            scenes where only some of its objects appear), or None for ``DEFAULT_CONF``.
        max_per_class: the most instances of one object an image of the model's dataset
            holds (1 for LM-O), the default limit on detections per class; None for no
            limit.
        refine: the pose refinement the model recommends (one of
            ``STORED_REFINEMENTS``; ``region`` needs the contour sidecar beside the
            model), used when none is asked for; None for no refinement.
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
    direct_pose: str | None = None
    conf_threshold: float | None = None
    max_per_class: int | None = None
    refine: str | None = None

    @property
    def num_classes(self) -> int:
        return len(self.class_names)

    @property
    def num_anchors(self) -> int:
        """A, predictors per grid cell (the same at every stride)."""
        return 1 if self.anchors is None else len(self.anchors[0])

    @property
    def default_conf(self) -> float:
        """The score threshold used when none is given: the model's, else ``DEFAULT_CONF``."""
        return DEFAULT_CONF if self.conf_threshold is None else self.conf_threshold

    @property
    def num_direct_channels(self) -> int:
        """D, the direct pose channels per predictor (0 for a keypoints-only model)."""
        return 0 if self.direct_pose is None else DIRECT_POSE_CHANNELS[self.direct_pose]

    @property
    def num_channels(self) -> int:
        """Values per predictor in ``raw``: 19 + C + D."""
        return CLASS_CHANNEL + self.num_classes + self.num_direct_channels

    @property
    def format_version(self) -> int:
        """The oldest format that holds this model: 2 with direct channels, else 1."""
        return 1 if self.direct_pose is None else 2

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
        values["bislim6d_format"] = self.format_version
        if self.direct_pose is None:
            del values["direct_pose"]  # a keypoints-only model stays a format-1 file
        for optional in ("conf_threshold", "max_per_class", "refine"):
            if values[optional] is None:
                del values[optional]
        return {k: json.dumps(v) for k, v in values.items()}

    @classmethod
    def from_metadata(cls, metadata: dict[str, str], source: str = "model") -> ModelSpec:
        """Parse and validate metadata; raise ModelFormatError naming the model and field."""
        missing = [k for k in _REQUIRED if k not in metadata]
        if missing:
            raise ModelFormatError(
                f"{source}: not a bislim6d model, metadata lacks {', '.join(missing)}"
            )
        version = _check_format(_decode(metadata, "bislim6d_format", source), source)
        values = {}
        for key in (k for k in FIELDS if k in metadata):
            try:
                values[key] = parse_field(key, _decode(metadata, key, source))
            except FieldError as exc:
                raise ModelFormatError(
                    f"{source}: invalid bislim6d metadata: {key} {exc}"
                ) from None
        spec = cls(**values)
        if version < spec.format_version:
            raise ModelFormatError(
                f"{source}: invalid bislim6d metadata: direct_pose needs bislim6d_format 2, "
                f"the file says {version}"
            )
        spec.validate(source)
        return spec

    def validate(self, source: str = "model") -> None:
        """Check value ranges and consistency; raise ModelFormatError listing the problems."""
        problems = self._class_problems() + self._geometry_problems()
        if self.keypoint_order != KEYPOINT_ORDER:
            problems.append(f"keypoint_order {self.keypoint_order!r} is not {KEYPOINT_ORDER!r}")
        if not (_is_int(self.pad_value) and 0 <= self.pad_value <= 255):
            problems.append(f"pad_value must be an integer 0..255, got {self.pad_value!r}")
        if self.direct_pose is not None and self.direct_pose not in DIRECT_POSE_CHANNELS:
            problems.append(
                f"direct_pose {self.direct_pose!r} is not one of {list(DIRECT_POSE_CHANNELS)}"
            )
        if self.conf_threshold is not None and not 0 <= self.conf_threshold <= 1:
            problems.append(f"conf_threshold must be from 0 to 1, got {self.conf_threshold!r}")
        if self.max_per_class is not None and not (
            _is_int(self.max_per_class) and self.max_per_class >= 1
        ):
            problems.append(f"max_per_class must be an integer >= 1, got {self.max_per_class!r}")
        if self.refine is not None and self.refine not in STORED_REFINEMENTS:
            problems.append(f"refine {self.refine!r} is not one of {list(STORED_REFINEMENTS)}")
        if self.camera_matrix is not None:
            problem = camera_problem(np.asarray(self.camera_matrix, np.float64))
            if problem is not None:
                problems.append(f"camera_matrix: {problem}")
        if problems:
            raise ModelFormatError(f"{source}: invalid bislim6d metadata: {'; '.join(problems)}")

    def _class_problems(self) -> list[str]:
        """Problems of the per-class fields: counts, shapes, finite and positive values."""
        C = self.num_classes
        if C == 0:
            return ["class_names: no classes"]
        problems = []
        if not (len(self.obj_ids) == len(self.symmetric) == len(self.diameters) == C):
            problems.append("class_names, obj_ids, diameters and symmetric differ in length")
        if len(set(self.obj_ids)) != len(self.obj_ids) or min(self.obj_ids, default=0) < 0:
            problems.append(f"obj_ids must be distinct integers >= 0, got {list(self.obj_ids)}")
        keypoints = np.asarray(self.keypoints_3d, np.float64)
        if keypoints.shape != (C, NUM_KEYPOINTS, 3):
            problems.append(f"keypoints_3d has shape {keypoints.shape}, want ({C}, 9, 3)")
        elif not (np.abs(keypoints) <= MAX_MODEL_MM).all():  # False for NaN too
            problems.append(f"keypoints_3d must be finite mm of magnitude <= {MAX_MODEL_MM:g}")
        diameters = np.asarray(self.diameters, np.float64)
        if not ((diameters > 0) & (diameters <= MAX_MODEL_MM)).all():
            got = diameters.tolist()
            problems.append(f"diameters must be positive mm <= {MAX_MODEL_MM:g}, got {got}")
        return problems

    def _geometry_problems(self) -> list[str]:
        """Problems of input_size, strides and anchors (checked in that order)."""
        size, strides = list(self.input_size), list(self.strides)
        if len(size) != 2 or not all(_is_int(v) and 0 < v <= MAX_INPUT_SIDE for v in size):
            return [f"input_size must be [H, W] of 1..{MAX_INPUT_SIDE} px, got {size}"]
        if not strides or not all(_is_int(s) and s > 0 for s in strides):
            return [f"strides must be positive integers, got {strides}"]
        if any(v % s for v in size for s in strides):
            return [f"input_size {size} is not a multiple of every stride {strides}"]
        problems = self._anchor_problems()
        if not problems and self.num_predictors > MAX_PREDICTORS:
            problems.append(
                f"input_size {size} and strides {strides} make {self.num_predictors} "
                f"predictors, more than the {MAX_PREDICTORS} this runtime accepts"
            )
        return problems

    def _anchor_problems(self) -> list[str]:
        """The anchor rule: one list per stride, each of the same count A of positive (w, h)."""
        if self.anchors is None:
            return []
        counts = [len(level) for level in self.anchors]
        if len(counts) != len(self.strides) or len(set(counts)) != 1 or counts[0] == 0:
            return [
                f"anchors must list, for each of the {len(self.strides)} strides, the same "
                f"number of [w, h] sizes, got {counts} per stride"
            ]
        try:
            sizes = np.asarray(self.anchors, np.float64)
        except (TypeError, ValueError):
            sizes = np.zeros(0)
        if sizes.shape[-1:] != (2,) or not ((sizes > 0) & (sizes <= MAX_INPUT_SIDE)).all():
            got = short_json(self.anchors)
            return [f"anchors must be [w, h] px of (0, {MAX_INPUT_SIDE}], got {got}"]
        return []


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _decode(metadata: dict[str, str], key: str, source: str) -> object:
    """The JSON value of one metadata entry; ModelFormatError naming the key otherwise."""
    return parse_json(metadata[key], f"{source}: metadata {key}", ModelFormatError)


def direct_channel(num_classes: int) -> int:
    """The first direct pose channel of a model with ``num_classes`` classes: 19 + C."""
    return CLASS_CHANNEL + num_classes


def _check_format(version: object, source: str) -> int:
    """The format number, written as a JSON number (what ``to_metadata`` writes) or string."""
    for known in FORMAT_VERSIONS:
        if not isinstance(version, bool) and version in (known, str(known)):
            return known
    raise ModelFormatError(
        f"{source}: bislim6d_format is {short_json(version)}; this runtime reads formats "
        f"{', '.join(map(str, FORMAT_VERSIONS))} (a JSON number or the same number as a string)"
    )
