"""``PoseEstimator``: the Python API of the runtime (image in, list of Detection out)."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from .camera import check_camera, load_camera
from .contract import INPUT_NAME, OUTPUT_NAME
from .detection import Detection
from .errors import CameraError, ModelFormatError
from .image import to_bgr8
from .letterbox import Letterbox, input_tensor
from .model import load_model
from .pnp import PnPSolver
from .postprocess import PostProcessor

STAGES = ("preprocess", "inference", "postprocess", "pnp")


class PoseEstimator:
    """Estimate 6D poses of a model's objects in images.

    Args:
        model_path: a bislim6d ONNX model (validated on load, ModelFormatError otherwise).
        camera: intrinsics K (3, 3) or a camera JSON file; default: the model's
            ``camera_matrix``. Each call may pass its own.
        conf: class-specific score threshold.
        iou: NMS IoU threshold.
        threads: onnxruntime intra-op threads, default ``os.cpu_count()``.
        pnp: PnP method, one of ``pnp.PNP_METHODS``.
        refine: refine each pose with ``solvePnPRefineLM``.
        max_detections: at most this many detections per image.

    OpenCV's own thread pool is set to one thread (``cv2.setNumThreads(1)``, process-wide)
    so that it does not compete with onnxruntime's threads.

    Example::

        estimator = PoseEstimator("model.onnx", camera="camera.json")
        for det in estimator(cv2.imread("image.png")):
            print(det.name, det.score, det.R, det.t)
        print(estimator.last_timings)  # ms per stage
    """

    def __init__(
        self,
        model_path: str | Path,
        camera: np.ndarray | str | Path | None = None,
        conf: float = 0.25,
        iou: float = 0.45,
        threads: int | None = None,
        pnp: str = "sqpnp",
        refine: bool = False,
        max_detections: int = 100,
    ) -> None:
        cv2.setNumThreads(1)
        self.model_path = Path(model_path)
        self.session, self.spec = load_model(model_path, threads)
        if isinstance(camera, (str, Path)):
            self.camera = load_camera(camera)
        elif camera is not None:
            self.camera = check_camera(camera)
        else:
            self.camera = self.spec.camera_matrix
        self.postprocessor = PostProcessor(
            self.spec, conf, iou, PnPSolver(pnp, refine), max_detections
        )
        self.last_timings: dict[str, float] = {}

    def preprocess(self, image: np.ndarray) -> tuple[np.ndarray, Letterbox]:
        """Image (any form ``to_bgr8`` takes) -> input (1, 3, H, W) float32, and its letterbox."""
        bgr = to_bgr8(image)
        letterbox = Letterbox.fit(bgr.shape[:2], self.spec.input_size)
        return input_tensor(letterbox.apply(bgr, self.spec.pad_value)), letterbox

    def infer(self, tensor: np.ndarray) -> np.ndarray:
        """Run the network: input (1, 3, H, W) -> raw (N, 19 + C)."""
        raw = self.session.run([OUTPUT_NAME], {INPUT_NAME: tensor})[0]
        expected = (self.spec.num_predictors, self.spec.num_channels)
        if raw.ndim != 3 or raw.shape[1:] != expected:
            raise ModelFormatError(
                f"{self.model_path}: output {OUTPUT_NAME!r} has shape {raw.shape}, "
                f"want (1, {expected[0]}, {expected[1]})"
            )
        return raw[0]

    def __call__(self, image: np.ndarray, camera: np.ndarray | None = None) -> list[Detection]:
        """Detections with poses for one image (BGR uint8; grey, BGRA, 16-bit also accepted).

        Args:
            image: the image.
            camera: K (3, 3) of this image; default the estimator's camera.

        Sets ``last_timings``: ms for preprocess, inference, postprocess, pnp.
        """
        K = self.camera if camera is None else np.asarray(camera, np.float64)
        if K is None:
            raise CameraError(
                f"{self.model_path}: no camera intrinsics: the model has no default camera_matrix; "
                "pass camera=K or a camera JSON"
            )
        start = time.perf_counter()
        tensor, letterbox = self.preprocess(image)
        preprocessed = time.perf_counter()
        raw = self.infer(tensor)
        inferred = time.perf_counter()
        detections = self.postprocessor(raw, letterbox, K)
        self.last_timings = {
            "preprocess": 1e3 * (preprocessed - start),
            "inference": 1e3 * (inferred - preprocessed),
            **self.postprocessor.last_timings,
        }
        return detections
