"""Scoring detections against BOP ground truth, per object and on average.

Matching, per image and object id: detections of that object are taken best score first;
each one is assigned to the still-unmatched ground-truth instance whose box (spanned by its
projected 9 keypoints) it overlaps most, or, if it overlaps none, whose projected centroid
is nearest. With one instance in the image this is simply the best-scoring detection.

False detections, per frame and object: the detections beyond the number of the frame's
instances of that object (all of them, targets or not), i.e. detections of objects that
are not in the image and duplicates. A detection of a present object in the wrong place is
not counted here: its instance fails the pose criteria instead.

Which instances count: all of a frame's instances, or, with BOP test targets
(``test_targets_bop19.json``), the ``inst_count`` most visible instances of each listed
object in the listed frames only. An instance without a matched detection, or whose
detection has no pose, fails every criterion.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .bop import BopDataset, Frame, GroundTruth, ObjectModel, read_json
from .detection import Detection
from .errors import DatasetError
from .keypoints import project
from .metrics import pose_correct, pose_errors
from .nms import box_iou
from .ply import read_ply

CRITERIA = ("proj_5px", "add_s_01d", "5cm5deg")
ERRORS = ("proj_px", "add_s_mm", "rot_deg", "trans_mm", "depth_pct")
MAX_METRIC_POINTS = 20000  # meshes with more vertices are subsampled (every k-th vertex)

FrameKey = tuple[int, int]  # (scene_id, im_id)
Targets = dict[FrameKey, dict[int, int]]  # frame -> obj_id -> instance count


def read_targets(path: str | Path) -> Targets:
    """BOP test targets: a list of {scene_id, im_id, obj_id, inst_count} (integers >= 0)."""
    entries = read_json(Path(path))
    keys = ("scene_id", "im_id", "obj_id", "inst_count")
    if not isinstance(entries, list):
        raise DatasetError(f"{path}: expected a list of {{{', '.join(keys)}}} objects")
    targets: Targets = {}
    for n, entry in enumerate(entries):
        values = [entry.get(k) for k in keys] if isinstance(entry, dict) else [None]
        if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in values):
            raise DatasetError(f"{path}: entry {n} must hold integers >= 0 {', '.join(keys)}")
        scene_id, im_id, obj_id, count = values
        targets.setdefault((scene_id, im_id), {})[obj_id] = count
    return targets


@dataclass
class InstanceResult:
    """The outcome for one ground-truth instance.

    Attributes:
        scene_id, im_id, obj_id, inst: which instance.
        detected: a detection of its object was matched to it.
        score: the matched detection's score (0 when none).
        errors: ``metrics.pose_errors`` of the matched pose, or None (no detection or no pose).
        correct: criterion -> passed (all False without a pose).
    """

    scene_id: int
    im_id: int
    obj_id: int
    inst: int
    detected: bool
    score: float = 0.0
    errors: dict[str, float] | None = None
    correct: dict[str, bool] = field(default_factory=lambda: dict.fromkeys(CRITERIA, False))


@dataclass
class Summary:
    """Aggregate over a set of instances: rates in [0, 1], median errors over posed instances.

    Medians, not means: a few wrong-object or flipped poses would dominate a mean.
    """

    instances: int
    recall: float
    rates: dict[str, float]
    median_errors: dict[str, float]

    @classmethod
    def of(cls, results: list[InstanceResult]) -> Summary:
        n = len(results)
        posed = [r.errors for r in results if r.errors is not None]
        return cls(
            n,
            sum(r.detected for r in results) / n if n else 0.0,
            {c: (sum(r.correct[c] for r in results) / n if n else 0.0) for c in CRITERIA},
            {
                e: (float(np.median([p[e] for p in posed])) if posed else float("nan"))
                for e in ERRORS
            },
        )


@dataclass
class EvaluationReport:
    """Per-instance results, per-object summaries, their mean and the pooled summary.

    Attributes:
        instances: one entry per counted ground-truth instance.
        per_object: obj_id -> Summary.
        mean: the unweighted mean over objects of recall and rates (the usual headline).
        pooled: the Summary of all instances together.
        names: obj_id -> display name.
        frames: how many frames were run.
        false_detections: obj_id -> false detections of it over those frames (module doc).
    """

    instances: list[InstanceResult]
    per_object: dict[int, Summary]
    mean: dict[str, float]
    pooled: Summary
    names: dict[int, str] = field(default_factory=dict)
    frames: int = 0
    false_detections: dict[int, int] = field(default_factory=dict)

    @property
    def false_per_frame(self) -> float:
        """Mean false detections per frame (all objects), 0 when no frame was run."""
        return sum(self.false_detections.values()) / self.frames if self.frames else 0.0

    @classmethod
    def of(
        cls,
        results: list[InstanceResult],
        names: dict[int, str] | None = None,
        frames: int = 0,
        false_detections: dict[int, int] | None = None,
    ) -> EvaluationReport:
        by_object: dict[int, list[InstanceResult]] = {}
        for r in results:
            by_object.setdefault(r.obj_id, []).append(r)
        per_object = {obj: Summary.of(rs) for obj, rs in sorted(by_object.items())}
        summaries = list(per_object.values())
        mean = {"recall": float(np.mean([s.recall for s in summaries])) if summaries else 0.0}
        for c in CRITERIA:
            mean[c] = float(np.mean([s.rates[c] for s in summaries])) if summaries else 0.0
        pooled = Summary.of(results)
        return cls(results, per_object, mean, pooled, names or {}, frames, false_detections or {})

    def to_json(self) -> dict:
        """JSON-serialisable dict (per_object and false_detections keyed by obj_id as a
        string)."""
        return {
            "mean": self.mean,
            "pooled": asdict(self.pooled),
            "frames": self.frames,
            "false_per_frame": self.false_per_frame,
            "false_detections": {str(obj): n for obj, n in self.false_detections.items()},
            "per_object": {
                str(obj): {"name": self.names.get(obj, str(obj)), **asdict(s)}
                for obj, s in self.per_object.items()
            },
            "instances": [asdict(r) for r in self.instances],
        }

    def table(self) -> str:
        """A plain-text table: one row per object (rates in percent, then median errors), then
        the mean over objects of the rates."""
        header = f"{'object':<14}{'n':>5}{'recall':>8}{'2D5px':>8}{'ADD(-S)':>9}{'5cm5deg':>9}"
        header += f"{'proj px':>9}{'ADD mm':>9}{'rot deg':>9}{'t mm':>8}{'z %':>7}"
        lines = [header]
        for obj, s in self.per_object.items():
            rates = _columns([100 * s.rates[c] for c in CRITERIA], (8, 9, 9))
            errs = _columns([s.median_errors[e] for e in ERRORS], (9, 9, 9, 8, 7))
            name = self.names.get(obj, str(obj))[:13]
            lines.append(f"{name:<14}{s.instances:>5}{100 * s.recall:>8.1f}{rates}{errs}")
        m = self.mean
        rates = _columns([100 * m[c] for c in CRITERIA], (8, 9, 9))
        lines.append(f"{'mean':<14}{self.pooled.instances:>5}{100 * m['recall']:>8.1f}{rates}")
        lines.append(
            "(proj px, ADD mm, rot deg, t mm, z % (depth error): medians over the instances "
            "with a pose)"
        )
        if self.frames:
            lines.append(self._false_line())
        return "\n".join(lines)

    def _false_line(self) -> str:
        """False detections per frame, in total and for the objects that had any."""
        worst = sorted(self.false_detections.items(), key=lambda item: -item[1])
        parts = [f"{self.names.get(obj, str(obj))} {n / self.frames:.2f}" for obj, n in worst if n]
        detail = f" ({', '.join(parts)})" if parts else ""
        return (
            f"false detections per frame: {self.false_per_frame:.2f}{detail} over {self.frames} "
            "frames (objects not in the image, duplicates)"
        )


def _columns(values: list[float], widths: tuple[int, ...]) -> str:
    return "".join(f"{v:>{w}.1f}" for v, w in zip(values, widths, strict=True))


def _projected_boxes(gts: list[GroundTruth], keypoints_3d: dict[int, np.ndarray], K: np.ndarray):
    projected = np.stack([project(keypoints_3d[g.obj_id], g.R, g.t, K) for g in gts])
    boxes = np.concatenate([projected.min(axis=1), projected.max(axis=1)], axis=1)
    return boxes, projected[:, 0]


def match(
    gts: list[GroundTruth],
    detections: list[Detection],
    K: np.ndarray,
    keypoints_3d: dict[int, np.ndarray],
) -> list[Detection | None]:
    """For each instance of ``gts`` (all of one object), its detection or None (see module doc)."""
    matched: list[Detection | None] = [None] * len(gts)
    if not gts or not detections:
        return matched
    boxes, centroids = _projected_boxes(gts, keypoints_3d, K)
    for det in sorted(detections, key=lambda d: -d.score):
        free = [i for i, m in enumerate(matched) if m is None]
        if not free:
            break
        ious = box_iou(det.box[None], boxes[free])[0]
        if ious.max() > 0:
            chosen = free[int(np.argmax(ious))]
        else:
            distances = np.linalg.norm(centroids[free] - det.keypoints[0], axis=1)
            chosen = free[int(np.argmin(distances))]
        matched[chosen] = det
    return matched


def counted_instances(frame: Frame, targets: Targets | None) -> list[GroundTruth]:
    """The ground-truth instances of a frame that are scored (see module doc)."""
    if targets is None:
        return list(frame.gt)
    wanted = targets.get((frame.scene_id, frame.im_id), {})
    chosen = []
    for obj_id, count in wanted.items():
        instances = [g for g in frame.gt if g.obj_id == obj_id]
        instances.sort(key=lambda g: -(g.visib_fract if g.visib_fract is not None else 1.0))
        chosen += instances[:count]
    return sorted(chosen, key=lambda g: g.inst)


class MetricPoints:
    """Model points for the metrics: ``models_eval/`` meshes if present, else ``models/``."""

    def __init__(self, dataset_root: Path, objects: dict[int, ObjectModel]) -> None:
        self.objects = objects
        eval_dir = dataset_root / "models_eval"
        self.folder = eval_dir if eval_dir.is_dir() else dataset_root / "models"
        self._cache: dict[int, np.ndarray] = {}

    def __call__(self, obj_id: int) -> np.ndarray:
        """(P, 3) mm points of an object; its 9 keypoints when the dataset has no mesh."""
        if obj_id not in self._cache:
            path = self.folder / f"obj_{obj_id:06d}.ply"
            if path.is_file():
                points = read_ply(path).vertices
                step = -(-len(points) // MAX_METRIC_POINTS)
                points = points[::step]
            else:
                points = self.objects[obj_id].keypoints
            self._cache[obj_id] = points
        return self._cache[obj_id]


def evaluate_frame(
    frame: Frame,
    detections: list[Detection],
    dataset: BopDataset,
    points: MetricPoints,
    targets: Targets | None = None,
) -> list[InstanceResult]:
    """Results of the counted instances of one frame given its detections."""
    results = []
    keypoints_3d = {obj: model.keypoints for obj, model in dataset.objects.items()}
    gts = counted_instances(frame, targets)
    for obj_id in sorted({g.obj_id for g in gts}):
        if obj_id not in dataset.objects:
            raise DatasetError(f"{dataset.root}: object {obj_id} is not in models_info.json")
        instances = [g for g in gts if g.obj_id == obj_id]
        dets = [d for d in detections if d.obj_id == obj_id]
        model = dataset.objects[obj_id]
        for gt, det in zip(instances, match(instances, dets, frame.K, keypoints_3d), strict=True):
            result = InstanceResult(frame.scene_id, frame.im_id, obj_id, gt.inst, det is not None)
            if det is not None:
                result.score = float(det.score)
            if det is not None and det.pose_ok:
                result.errors = pose_errors(
                    points(obj_id), det.R, det.t, gt.R, gt.t, frame.K, model.symmetric
                )
                result.correct = pose_correct(result.errors, model.diameter)
            results.append(result)
    return results


def false_detections(frame: Frame, detections: list[Detection]) -> dict[int, int]:
    """obj_id -> detections of it beyond the frame's instances of it (module doc); objects
    without any are left out."""
    extra = Counter(d.obj_id for d in detections)
    extra.subtract(g.obj_id for g in frame.gt)
    return {obj: n for obj, n in extra.items() if n > 0}


def frames_to_evaluate(dataset: BopDataset, targets: Targets | None) -> list[Frame]:
    """The dataset's frames, restricted to those in the targets when given."""
    if targets is None:
        return list(dataset.frames)
    return [f for f in dataset.frames if (f.scene_id, f.im_id) in targets]


def evaluate(
    dataset: BopDataset,
    detect: Callable[[Frame], list[Detection]],
    targets: Targets | None = None,
    frames: Iterable[Frame] | None = None,
    names: dict[int, str] | None = None,
) -> EvaluationReport:
    """Run ``detect`` on frames of a dataset and score it.

    Args:
        dataset: the BOP dataset (ground truth, cameras, models).
        detect: frame -> detections in that frame's image (e.g. a PoseEstimator on
            ``read_image(frame.rgb_path)`` with ``camera=frame.K``).
        targets: optional BOP test targets (``read_targets``).
        frames: the frames to run (default ``frames_to_evaluate(dataset, targets)``); pass a
            progress-bar-wrapped list here.
        names: obj_id -> display name for the table.

    Returns:
        The EvaluationReport.
    """
    points = MetricPoints(dataset.root, dataset.objects)
    frames = frames_to_evaluate(dataset, targets) if frames is None else frames
    results = []
    false: Counter[int] = Counter()
    count = 0
    for frame in frames:
        detections = _detections(detect, frame)
        results += evaluate_frame(frame, detections, dataset, points, targets)
        false.update(false_detections(frame, detections))
        count += 1
    return EvaluationReport.of(results, names, count, dict(sorted(false.items())))


def _detections(detect: Callable[[Frame], list[Detection]], frame: Frame) -> list[Detection]:
    """``detect(frame)``, checked to be a list (or tuple) of Detection."""
    found = detect(frame)
    if isinstance(found, list | tuple):
        stray = next((d for d in found if not isinstance(d, Detection)), None)
        if stray is None:
            return list(found)
        kind = f"a {type(found).__name__} with an item of type {type(stray).__name__}"
    else:
        kind = type(found).__name__
    raise TypeError(
        f"detect returned {kind} for scene {frame.scene_id} image {frame.im_id}; expected a "
        "list of Detection (what PoseEstimator returns)"
    )
