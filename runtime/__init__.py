"""bislim6d runtime: ONNX model -> 6D poses with onnxruntime, numpy and OpenCV only (no torch).

``from bislim6d.runtime import PoseEstimator, Detection`` are imported lazily so that the
light modules (``contract``, ``keypoints``, ``bop``, ``metrics``) load without onnxruntime.
"""

from __future__ import annotations

import importlib

_LAZY = {
    "PoseEstimator": "bislim6d.runtime.estimator",
    "Detection": "bislim6d.runtime.detection",
    "ModelSpec": "bislim6d.runtime.contract",
    "BopDataset": "bislim6d.runtime.bop",
    "evaluate": "bislim6d.runtime.evaluation",
}

__all__ = list(_LAZY)


def __getattr__(name: str) -> object:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'bislim6d.runtime' has no attribute {name!r}")
