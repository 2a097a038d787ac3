"""Following objects through a video or an ordered image sequence.

``Tracker`` runs the network on the first frame and then on every ``detect_every``-th
frame; on the frames in between it refines each tracked object's pose from its pose in
the previous frame by region refinement alone (``region.py``), which costs milliseconds
per object instead of a network pass. A track whose fit quality falls below
``keep_ratio`` times its quality on its first followed frame (the object moved too far,
left the frame or got occluded) makes the next frame a detection frame. Each object
keeps a track id from one detection frame to the next when a new detection of its class
lies near its tracked position. On a scheduled detection frame (no track lost) each such
detection takes its track's pose, followed onto the frame, where that fits the image
better (higher fit quality) than the refined detection: a track that still fits is
often closer than the network's pose.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import replace

import numpy as np

from . import checks
from .camera import check_camera
from .detection import Detection
from .errors import CameraError, OptionError
from .estimator import PoseEstimator
from .image import to_bgr8
from .keypoints import project
from .nms import keypoint_boxes
from .postprocess import Timings
from .region import RegionRefiner, RegionSettings

#: Following a pose from the previous frame: two 1 px steps (objects move little between
#: frames). Chosen on a rendered 30-frame sequence (synth seed 0), never on the sequence
#: the results are reported on: the 5 steps of 2, 1, 1, 1, 1 px that detections were
#: first refined with drift further each frame (20.4% ADD(-S), 7.4 ms per object); 1, 2,
#: 3 and 5 steps of 1 px gave 25.8, 25.4, 25.8 and 22.9% at 1.7-4.0 ms, and 2, 1 px 22.5%.
#: One step was as good there but cannot follow a box moving 6.5 px per frame
#: (tests/runtime/test_tracking.py); two can. Histograms from a narrower ring (6, 10 or
#: 14 px instead of 20) scored 28.3-28.7% there, but with 10 px the test's fast box is
#: lost (its stale outline's ring takes in the other side), so the ring stays 20 px.
#: No keypoint term: a followed track's keypoints are its last pose's projections, not
#: the network's. No histogram prior count: with one (0.5), tracking the Lite0 model's
#: detections scored 23.8 instead of 25.8% on the seed-0 sequence and 54.0 instead of
#: 53.7% on the seed-2 one (detection frames refined with the defaults either way).
#: The histograms are retaken before the second step, as the detections' default
#: (retakes before steps 1 and 3) implies for two steps; that came with that default and
#: was not chosen for following on its own (seed-4 tracking with it: region_refine.md).
#: Without it (one take per followed frame, cheaper) the seed-0 and seed-2 sequences
#: scored the same on average (30.4 and 59.1% against 28.3 and 61.2%; a 14 px ring
#: without it: 26.2 and 54.7%; benchmarks/results/follow_selection.md), but the test's
#: box that moves 8 mm per frame was lost in one frame of six, so the retake stays.
FOLLOW_SETTINGS = RegionSettings(
    scales=(1.0, 1.0), keypoint_weight=0.0, histogram_prior=0.0, histogram_refresh=(1,)
)


class Tracker:
    """Poses through a sequence of frames: detect, then follow by region refinement.

    Args:
        estimator: a ``PoseEstimator`` made with ``refine="region"`` (its detections are
            refined too).
        detect_every: run the network on every N-th frame (1: on every frame).
        follow: settings of the refinement on the frames in between.
        keep_ratio: in [0, 1]; a track whose fit quality (``RegionRefiner.refine``)
            falls below this share of its quality on its first followed frame makes the
            next frame a detection frame (objects differ in how well they fit at best,
            so the test is relative).

    Call it on the frames in order, like the estimator: ``tracker(image, camera=K)``
    returns the frame's detections, each with its ``track_id``; ``last_timings`` and
    ``last_detected`` (whether the network ran) describe the last call. Not thread-safe:
    a tracker follows one sequence.
    """

    def __init__(
        self,
        estimator: PoseEstimator,
        detect_every: int = 10,
        follow: RegionSettings = FOLLOW_SETTINGS,
        keep_ratio: float = 0.5,
    ) -> None:
        if estimator.region_refiner is None:
            raise OptionError('tracking needs an estimator made with refine="region"')
        self.estimator = estimator
        self.follower = RegionRefiner(estimator.region_refiner.models, follow)
        self.detect_every = checks.count("detect_every", detect_every)
        self.keep_ratio = checks.probability("keep_ratio", keep_ratio)
        self.tracks: list[Detection] = []
        self._first_quality: dict[int, float] = {}  # track id -> quality, first followed frame
        self.last_timings: Timings = {}
        self.last_detected = False
        self._since_detection = 0
        self._lost = True
        self._ids = itertools.count()

    def __call__(self, image: np.ndarray, camera: np.ndarray | None = None) -> list[Detection]:
        """The frame's detections with track ids (see the class)."""
        K = self.estimator.camera if camera is None else check_camera(camera, "camera")
        if K is None:
            raise CameraError("tracking: no camera intrinsics; pass camera=K")
        bgr = to_bgr8(image)  # once per frame; the estimator takes it as it is
        self.last_detected = self._lost or self._since_detection % self.detect_every == 0
        if self.last_detected:
            detections, qualities = self.estimator.estimate(bgr, camera=K)
            self.last_timings = dict(self.estimator.last_timings)
            detections = self._matched(detections)
            if not self._lost:  # the tracks still fit: they compete with the detections
                start = time.perf_counter()
                detections = self._better_of(bgr, K, detections, qualities)
                self.last_timings["refine"] += 1e3 * (time.perf_counter() - start)
            self.tracks = detections
            self._first_quality = {}
            # nothing that can be followed (no detection refined): detect again next frame
            self._since_detection, self._lost = 1, all(q is None for q in qualities)
        else:
            self.tracks = self._followed(bgr, K)
            self._since_detection += 1
        return list(self.tracks)

    def _followed(self, bgr: np.ndarray, K: np.ndarray) -> list[Detection]:
        """The tracks refined on this frame from their last poses, keypoints re-projected."""
        start = time.perf_counter()
        refined, quality = self.follower.refine(bgr, K, self.tracks)
        followed = []
        for detection, fit in zip(refined, quality, strict=True):
            if fit is None:  # no pose or no contours: cannot be followed
                continue
            first = self._first_quality.setdefault(detection.track_id, fit)
            self._lost |= fit < self.keep_ratio * first
            followed.append(self._reprojected(detection, K))
        self._lost |= not followed  # nothing left to follow: look again
        # the estimator's stages did not run: 0 ms, so that every frame has the same keys
        self.last_timings = dict.fromkeys(self.last_timings, 0.0)
        self.last_timings["refine"] = 1e3 * (time.perf_counter() - start)
        return followed

    def _better_of(
        self,
        bgr: np.ndarray,
        K: np.ndarray,
        detections: list[Detection],
        qualities: list[float | None],
    ) -> list[Detection]:
        """The detections (with track ids, refined, of fit ``qualities``), each taking its
        track's pose followed onto this frame instead where that fits better."""
        followed, followed_quality = self.follower.refine(bgr, K, self.tracks)
        tracked = {
            track.track_id: (track, fit)
            for track, fit in zip(followed, followed_quality, strict=True)
            if fit is not None
        }
        chosen = []
        for detection, fit in zip(detections, qualities, strict=True):
            track, track_fit = tracked.get(detection.track_id, (None, -1.0))
            if fit is not None and track_fit > fit:
                followed_pose = replace(detection, R=track.R, t=track.t, fit=track_fit)
                detection = self._reprojected(followed_pose, K)
            chosen.append(detection)
        return chosen

    def _reprojected(self, detection: Detection, K: np.ndarray) -> Detection:
        """The detection with keypoints (and box) projected from its pose."""
        keypoints = project(self.estimator.spec.keypoints_3d[detection.class_id],
                            detection.R, detection.t, K)  # fmt: skip
        return replace(detection, keypoints=keypoints, box=keypoint_boxes(keypoints[None])[0])

    def _matched(self, detections: list[Detection]) -> list[Detection]:
        """New detections (same order) with track ids: an earlier track's when it is of the
        same class and its centre lies within half the new box's diagonal (best-scoring
        detections choose first), else a new one."""
        previous = dict(enumerate(self.tracks))
        track_ids = {}
        for index in sorted(range(len(detections)), key=lambda i: -detections[i].score):
            detection = detections[index]
            best, best_distance = None, 0.5 * np.linalg.norm(detection.box[2:] - detection.box[:2])
            for i, track in previous.items():
                distance = np.linalg.norm(track.keypoints[0] - detection.keypoints[0])
                if track.class_id == detection.class_id and distance <= best_distance:
                    best, best_distance = i, distance
            track_ids[index] = next(self._ids) if best is None else previous.pop(best).track_id
        return [replace(d, track_id=track_ids[i]) for i, d in enumerate(detections)]
