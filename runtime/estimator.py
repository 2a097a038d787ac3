"""``PoseEstimator``: the Python API of the runtime (image in, list of Detection out)."""

from __future__ import annotations

import threading
import time
import warnings
from pathlib import Path

import cv2
import numpy as np

from . import checks
from .camera import check_camera, load_camera
from .contours import contour_sidecar_path, load_contour_models
from .contract import (
    DEFAULT_IOU,
    DEFAULT_MAX_DETECTIONS,
    INPUT_NAME,
    OUTPUT_NAME,
    STORED_REFINEMENTS,
)
from .detection import Detection
from .errors import Bislim6dWarning, CameraError, ModelFormatError, OptionError, first_line
from .image import to_bgr8
from .letterbox import Letterbox, input_tensor
from .model import load_model
from .openvino_backend import DEFAULT_PRECISION, OpenVinoSession
from .pnp import PnPSolver
from .postprocess import PostProcessor, Timings
from .region import RegionRefiner, RegionSettings

#: Pose refinements: "none", "lm" (keypoint Levenberg-Marquardt), "region" (contour).
REFINEMENTS = ("none", *STORED_REFINEMENTS)
#: What ``refine`` takes: a refinement, or None for the model's (``ModelSpec.refine``, else
#: "none").
REFINE_MODES = (None, *REFINEMENTS)
#: Test-time augmentation: (dx, dy) input px by which each pass shifts the image in its
#: letterbox. Half a cell of the finest (stride 8) grid along the diagonal, both ways, so
#: every grid level sees the object at other sub-cell positions.
TTA_SHIFTS = ((0, 0), (4, 4), (-4, -4))
NO_SHIFT = ((0, 0),)


class PoseEstimator:
    """Estimate 6D poses of a model's objects in images.

    Args:
        model_path: a bislim6d ONNX model (validated on load, ModelFormatError otherwise).
        camera: intrinsics K (3, 3) or a camera JSON file; default: the model's
            ``camera_matrix``. Each call may pass its own.
        conf: class-specific score threshold, in [0, 1]; None (default) for the model's
            ``conf_threshold``, else ``contract.DEFAULT_CONF`` (0.25).
        iou: NMS IoU threshold, in [0, 1].
        threads: inference threads (1..``model.MAX_THREADS``), default
            ``os.cpu_count()``.
        pnp: PnP method, one of ``pnp.PNP_METHODS``.
        refine: how each pose is refined: ``"none"``, ``"lm"`` (``solvePnPRefineLM`` on
            the keypoints) or ``"region"`` (aligning the object's contour with the image,
            ``region.py``; needs the contour sidecar beside the model, see
            ``contours.contour_sidecar_path``); None (default) for the model's
            ``refine`` (without its sidecar: a ``Bislim6dWarning`` and none), else none.
        max_detections: at most this many detections per image (>= 1).
        tta: test-time augmentation: run the network on the image shifted by each of
            ``TTA_SHIFTS`` and fuse all passes' candidates in one NMS (about
            ``len(TTA_SHIFTS)`` times the preprocess and inference time).
        max_per_class: at most this many detections of each class per image (the
            best-scoring after NMS); None (default) for the model's ``max_per_class``
            (no limit where its metadata has none), 0 for no limit.
        backend: inference engine, one of ``model.BACKENDS`` (``openvino`` needs
            ``pip install "bislim6d[openvino]"``).
        precision: OpenVINO's inference precision, one of
            ``openvino_backend.OPENVINO_PRECISIONS`` (onnxruntime ignores it).
        pose: how poses are made, one of ``postprocess.POSE_MODES``; None for the
            model's default (``pnp``, or ``postprocess.DEFAULT_DIRECT_POSE`` for models
            with direct pose channels).
        refine_steps: Gauss-Newton steps of ``refine="region"`` (>= 1); None for the
            ``RegionSettings`` default (5). Fewer are faster and recover less of the
            network's pose error (``RegionSettings.with_steps``).

    Options out of range raise ``OptionError`` (a ValueError), bad cameras ``CameraError``.
    One estimator may be called from several threads; ``last_timings`` is per thread.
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
        conf: float | None = None,
        iou: float = DEFAULT_IOU,
        threads: int | None = None,
        pnp: str = "sqpnp",
        refine: str | None = None,
        max_detections: int = DEFAULT_MAX_DETECTIONS,
        tta: bool = False,
        max_per_class: int | None = None,
        backend: str = "onnxruntime",
        precision: str = DEFAULT_PRECISION,
        pose: str | None = None,
        refine_steps: int | None = None,
    ) -> None:
        if refine not in REFINE_MODES:
            raise OptionError(f"unknown refinement {refine!r}; choose from {REFINEMENTS}")
        if refine_steps is not None and refine not in (None, "region"):
            raise OptionError(f'refine_steps applies to refine="region", not {refine!r}')
        settings = None if refine_steps is None else RegionSettings().with_steps(refine_steps)
        self.shifts = TTA_SHIFTS if checks.flag("tta", tta) else NO_SHIFT
        cv2.setNumThreads(1)
        self.model_path = Path(model_path)
        self.backend = backend
        self.session, self.spec = load_model(model_path, threads, backend, precision)
        #: the refinement this estimator runs: "none", "lm" or "region"
        self.refine = refine or self.spec.refine or "none"
        if refine_steps is not None and self.refine != "region":
            raise OptionError(
                f"refine_steps (--refine-steps) sets the steps of region refinement; the "
                f"metadata of {model_path} asks for {self.refine!r}: ask for region too "
                '(refine="region", --refine region)'
            )
        solver = PnPSolver(pnp, self.refine == "lm")
        if isinstance(camera, (str, Path)):
            self.camera = load_camera(camera)
        elif camera is not None:
            self.camera = check_camera(camera, "camera")
        else:
            self.camera = self.spec.camera_matrix
        self.postprocessor = PostProcessor(
            self.spec, conf, iou, solver, max_detections, max_per_class, pose
        )
        self.region_refiner = None
        if self.refine == "region":
            self.region_refiner = self._region_refiner(settings, models_own=refine is None)
            if self.region_refiner is None:  # the model's own, without its sidecar
                self.refine = "none"
        self._local = threading.local()

    def _region_refiner(
        self, settings: RegionSettings | None, models_own: bool
    ) -> RegionRefiner | None:
        """The refiner over the model's contour sidecar, with ``settings`` (None: the
        defaults). Without a usable sidecar: ModelFormatError when region refinement was
        asked for, and a Bislim6dWarning and None (no refinement) when it is the model's
        own default (``models_own``), which is a recommendation, not a requirement."""
        sidecar = contour_sidecar_path(self.model_path)
        try:
            models = load_contour_models(sidecar, self.spec.obj_ids, self.spec.diameters)
        except ModelFormatError as exc:
            if not models_own:
                raise
            warnings.warn(
                f"{exc}; running without the region refinement that the model's metadata "
                'asks for (refine="none" / --refine none says so and silences this)',
                Bislim6dWarning,
                stacklevel=3,
            )
            return None
        control_points = dict(zip(self.spec.obj_ids, self.spec.keypoints_3d, strict=True))
        return RegionRefiner(models, settings, control_points)

    @property
    def precision(self) -> str | None:
        """The precision OpenVINO runs the network in (``f32``, ``bf16``); None with
        onnxruntime, which runs the graph as it is."""
        return self.session.precision if isinstance(self.session, OpenVinoSession) else None

    @property
    def threads(self) -> int:
        """The backend's inference threads."""
        if isinstance(self.session, OpenVinoSession):
            return self.session.threads
        return self.session.get_session_options().intra_op_num_threads

    @property
    def last_timings(self) -> Timings:
        """ms per stage of this thread's last call: preprocess, inference, postprocess, pnp."""
        return getattr(self._local, "timings", {})

    def preprocess(self, image: np.ndarray) -> tuple[np.ndarray, Letterbox]:
        """Image (any form ``to_bgr8`` takes) -> input (1, 3, H, W) float32, and its letterbox."""
        return self._inputs(to_bgr8(image), NO_SHIFT)[0]

    def _inputs(
        self, bgr: np.ndarray, shifts: tuple[tuple[int, int], ...]
    ) -> list[tuple[np.ndarray, Letterbox]]:
        """(input (1, 3, H, W) float32, letterbox) of a BGR image for each (dx, dy) shift px."""
        centred = Letterbox.fit(bgr.shape[:2], self.spec.input_size)
        letterboxes = [centred.shifted(dx, dy) for dx, dy in shifts]
        return [(input_tensor(lb.apply(bgr, self.spec.pad_value)), lb) for lb in letterboxes]

    def infer(self, tensor: np.ndarray) -> np.ndarray:
        """Run the network: input (1, 3, H, W) -> raw (N, 19 + C + D); ModelFormatError when
        the backend fails to run it or the output has the wrong shape."""
        try:
            raw = self.session.run([OUTPUT_NAME], {INPUT_NAME: tensor})[0]
        except Exception as exc:  # the backends raise several unrelated exception types
            message = f"{self.model_path}: {self.backend} failed ({first_line(exc)})"
            raise ModelFormatError(message) from None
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
            camera: K (3, 3) of this image (checked like the estimator's); default the
                estimator's camera.

        Sets this thread's ``last_timings``: ms for preprocess, inference (both summed over
        the TTA passes), postprocess, pnp, and refine with ``refine="region"``.
        """
        return self.estimate(image, camera)[0]

    def estimate(
        self, image: np.ndarray, camera: np.ndarray | None = None
    ) -> tuple[list[Detection], list[float | None]]:
        """``__call__``'s detections, and each one's fit quality in [0, 1] after region
        refinement (``RegionRefiner.refine``; None without ``refine="region"`` or where
        it did not refine)."""
        K = self.camera if camera is None else check_camera(camera, "camera")
        if K is None:
            raise CameraError(
                f"{self.model_path}: no camera intrinsics: the model has no default camera_matrix; "
                "pass camera=K or a camera JSON"
            )
        start = time.perf_counter()
        bgr = to_bgr8(image)
        inputs = self._inputs(bgr, self.shifts)
        preprocessed = time.perf_counter()
        passes = [(self.infer(tensor), letterbox) for tensor, letterbox in inputs]
        inferred = time.perf_counter()
        detections, post_timings = self.postprocessor.timed(passes, K)
        self._local.timings = {
            "preprocess": 1e3 * (preprocessed - start),
            "inference": 1e3 * (inferred - preprocessed),
            **post_timings,
        }
        qualities: list[float | None] = [None] * len(detections)
        if self.region_refiner is not None:
            refine_start = time.perf_counter()
            detections, qualities = self.region_refiner.refine(bgr, K, detections)
            self._local.timings["refine"] = 1e3 * (time.perf_counter() - refine_start)
        return detections, qualities
