"""Region-based pose refinement (after SRT3D, Stoiber et al. 2020/2022), numpy + OpenCV.

From a pose, the contour points of the nearest view of the object's sparse viewpoint
model (``contours.py``) are projected into the image. Along each point's projected
outward normal a correspondence line is sampled; per-pixel foreground probabilities come
from colour histograms (5 bits per channel, with a prior count in every bin) of the
pixels along the lines just inside and just outside the projected outline, taken at the
start and again after the first and the third step. Each line gives a distribution over
where the real contour crosses it (the product of smoothed step functions), and one
Gauss-Newton step moves the pose so that the projected contour goes to the lines' mean
crossings, each weighted by the inverse variance of its crossing and a Cauchy weight of
its distance. Steps run at a given segment length each (5 steps of 1 px by default;
longer segments reach further but were worse here), with a Tikhonov prior that keeps
each step small. Pixels covered by nearer detected objects (their projected outlines)
count for neither side. Optionally the detection's 2D keypoints join the steps as a
term on the rotation (``keypoint_weight``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from . import checks
from .contours import ContourModel
from .detection import Detection
from .errors import OptionError
from .keypoints import to_pixels

#: Colour quantisation of the histograms: 2**BITS levels per channel.
HISTOGRAM_BITS = 5
#: px the crop around an object reaches beyond its lines and ring (room for the pose to move
#: before the histograms are taken afresh).
CROP_SLACK_PX = 8
#: px: a contour point fits where its line's crossing is at most this far from it.
FIT_PX = 1.5


@dataclass(frozen=True)
class RegionSettings:
    """Knobs of the refinement. The defaults were chosen on the real ``train_blocks``
    frames (from ground-truth poses perturbed by 8 degrees and 4% of depth, then from a
    Lite0 model's poses) and on a rendered sequence, never on ``val_blocks``: five 1 px
    steps gave more ADD(-S) than a 2 px step and four 1 px steps (train_blocks 57.8 ->
    61.2%, rendered 30.8 -> 32.1%) and one histogram per object instead of two. The
    keypoints' weight (tried: 0.02, 0.05, 0.1, 0.2) is the largest whose mean ADD(-S)
    change over train_blocks (Lite0), the rendered sequence and train_blocks (shipped
    network) stayed within a point: -0.4, -1.3, +0.1 at 0.1 (0.2: -1.4 on average),
    while 5cm5deg rose 47.0 -> 57.3%, 13.3 -> 15.0% and 44.1 -> 54.1%. The keypoints as
    a term on the whole pose (depth too) lost ADD(-S) (61.2 -> 59.7% at 0.05). Histograms
    of 4 bits per channel, or taken afresh before every step, lost ADD(-S) on train_blocks
    (both tried without a prior count).
    The histograms' prior count and their one retake were chosen on six sets, none of
    them ``val_blocks`` (``benchmarks/region_selection.py``, results in
    ``benchmarks/results/region_selection.md``): ADD(-S) from the shipped network's
    poses on train_blocks 55.6 -> 57.9%, from those poses perturbed 43.2 -> 45.7%; from
    the Lite0 model's 60.8 -> 62.9% and 45.5 -> 49.4%, and 30.8 -> 32.1% and 20.4 ->
    27.6% on two rendered sequences (one retake, before step 3). Prior counts of 0.3
    and 1.0 and a retake before step 2 or 4 instead scored within a point or two of
    these, either way. Two retakes, before steps 1 and 3 (the default), scored higher on
    five of the six sets (57.7, 46.4, 63.0, 50.9, 32.5, 31.1%: +1.0 on average) and were
    first set aside for their cost (+0.5 ms per object); on a 2-core Xeon with AMX the
    refinement costs 2.7-2.9 ms per object with them (2.3-2.4 without;
    ``benchmarks/results/region_refine.md``), within the 3 ms budget, so they are the
    default.

    Attributes:
        scales: px per line segment, one Gauss-Newton step each, coarse to fine; the
            colour histograms are taken afresh whenever the scale changes.
        segments: samples per correspondence line.
        slope: px, smoothness of the step functions (per segment).
        step_contrast: how sure a step function is of its side, in (0, 0.5).
        rotation_prior: 1/rad^2 Tikhonov weight of a step's rotation.
        translation_prior: 1/mm^2 Tikhonov weight of a step's translation.
        ring: px, how far inside and outside the contour the histograms look.
        robust: Cauchy weights on the lines' crossings, scale ``robust`` x the segment
            length in px (0: plain least squares).
        keypoint_weight: 1/px^2 weight of each detection's 2D keypoints (the network's
            projections of the control points) in every step's rotation, next to the
            contour's lines (0: contour alone). The lines fix depth and the outline; the
            keypoints hold the rotation the network saw (their reprojection error enters
            as a function of the rotation alone).
        keypoint_robust: px, Cauchy scale of the keypoints' residuals.
        histogram_prior: a count added to every colour bin of both histograms (a
            Dirichlet prior): a colour seen once or twice among a few thousand pixels no
            longer reads as certain foreground or background (0: none).
        histogram_refresh: steps (0-based) before which the histograms are taken afresh
            around the current pose, besides the first step and wherever the scale
            changes.
    """

    scales: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0)
    segments: int = 16
    slope: float = 0.5
    step_contrast: float = 0.45
    rotation_prior: float = 100.0
    translation_prior: float = 0.01
    ring: int = 20
    robust: float = 2.0
    keypoint_weight: float = 0.1
    keypoint_robust: float = 4.0
    histogram_prior: float = 0.5
    histogram_refresh: tuple[int, ...] = (1, 3)

    def __post_init__(self) -> None:
        """OptionError naming the first setting out of its range."""
        for scale in _tuple("scales", self.scales, empty=False):
            checks.non_negative("scales", scale, positive=True)
        for step in _tuple("histogram_refresh", self.histogram_refresh):
            checks.count("histogram_refresh", step)  # steps past the last one never come
        if checks.count("segments", self.segments) < 2:
            raise OptionError(f"segments must be at least 2 (per line), got {self.segments}")
        checks.count("ring", self.ring)
        for name in ("slope", "keypoint_robust"):
            checks.non_negative(name, getattr(self, name), positive=True)
        for name in ("rotation_prior", "translation_prior", "robust", "keypoint_weight",
                     "histogram_prior"):  # fmt: skip
            checks.non_negative(name, getattr(self, name))
        if not 0 < checks.non_negative("step_contrast", self.step_contrast) < 0.5:
            raise OptionError(f"step_contrast must lie in (0, 0.5), got {self.step_contrast!r}")

    def with_steps(self, steps: int) -> RegionSettings:
        """These settings with ``steps`` Gauss-Newton steps: the first ``steps`` scales
        (the last one repeated beyond them) and the histogram retakes before them. Fewer
        steps cost less (0.27-0.36 ms per object per step on a 2-core AVX2 EPYC) and
        recover less (benchmarks/results/region_refine.md, "Fewer steps")."""
        steps = checks.count("steps", steps)
        scales = self.scales[:steps] + self.scales[-1:] * max(0, steps - len(self.scales))
        refresh = tuple(step for step in self.histogram_refresh if step < steps)
        return replace(self, scales=scales, histogram_refresh=refresh)


def _tuple(name: str, value: object, empty: bool = True) -> tuple:
    """``value`` when it is a tuple (non-empty unless ``empty``), else OptionError."""
    if not isinstance(value, tuple) or not (value or empty):
        kind = "a tuple" if empty else "a non-empty tuple"
        raise OptionError(f"{name} must be {kind}, got {value!r}")
    return value


class RegionRefiner:
    """Refines detections' poses against the image's regions.

    Args:
        models: {obj_id: ContourModel} (from a contour sidecar).
        settings: RegionSettings.
        control_points: {obj_id: (9, 3) mm} the objects' control points (the model's
            ``keypoints_3d``), for ``settings.keypoint_weight``; without them the
            keypoints are not used.
    """

    def __init__(
        self,
        models: dict[int, ContourModel],
        settings: RegionSettings | None = None,
        control_points: dict[int, np.ndarray] | None = None,
    ):
        self.models = models
        self.settings = settings or RegionSettings()
        self.control_points = control_points or {}

    def __call__(
        self, image: np.ndarray, K: np.ndarray, detections: list[Detection]
    ) -> list[Detection]:
        """``refine``'s detections alone."""
        return self.refine(image, K, detections)[0]

    def refine(
        self, image: np.ndarray, K: np.ndarray, detections: list[Detection]
    ) -> tuple[list[Detection], list[float | None]]:
        """Detections (same order) with refined R, t and ``fit`` where they have a pose
        and a model, and each one's fit quality in [0, 1] (None where not refined; also
        the refined detection's ``fit``): the share of its contour points whose line, at
        the last step, puts the image's contour within ``FIT_PX`` of them (0 when the
        object is off the image). All objects step
        together (one array operation per step for all of them).

        Args:
            image: (H, W, 3) BGR uint8.
            K: (3, 3) intrinsics of ``image``.
            detections: as the estimator returns them; ``obj_id`` picks the model.
        """
        posed = [i for i, d in enumerate(detections) if d.pose_ok and d.obj_id in self.models]
        refined, quality = list(detections), [None] * len(detections)
        if not posed:
            return refined, quality
        chosen = [detections[i] for i in posed]
        R = np.stack([d.R for d in chosen]).astype(np.float64)
        t = np.stack([d.t for d in chosen]).astype(np.float64)
        anchors = self._anchors(chosen)
        fits = self._steps(image, K, [d.obj_id for d in chosen], R, t, anchors)
        for j, i in enumerate(posed):
            quality[i] = float(fits[j])
            refined[i] = replace(detections[i], R=R[j], t=t[j], fit=quality[i])
        return refined, quality

    def _anchors(self, detections: list[Detection]) -> _Keypoints | None:
        """The detections' keypoints and control points, when the settings weigh them."""
        if self.settings.keypoint_weight <= 0 or not self.control_points:
            return None
        known = [d.obj_id in self.control_points for d in detections]
        return _Keypoints(
            np.stack([self.control_points.get(d.obj_id, np.zeros((9, 3))) for d in detections]),
            np.stack([d.keypoints for d in detections]).astype(np.float64),
            self.settings.keypoint_weight * np.array(known, np.float64),
        )

    def _steps(
        self,
        image: np.ndarray,
        K: np.ndarray,
        obj_ids: list[int],
        R: np.ndarray,
        t: np.ndarray,
        anchors: _Keypoints | None,
    ) -> np.ndarray:
        """Run the Gauss-Newton steps on N objects, updating R (N, 3, 3) and t (N, 3) mm in
        place; returns each one's fit quality (N,). An object stops stepping when it is
        off the image or fewer than 6 of its lines tell anything. Each object ignores the
        pixels inside the outlines of the objects nearer than it, at their starting poses.
        ``anchors`` (the N detections' keypoints) add their terms to every step."""
        s = self.settings
        models = [self.models[o] for o in obj_ids]
        regions: list[_Region | None] = [None] * len(models)
        quality = np.zeros(len(models))
        active = np.ones(len(models), bool)
        prior = np.diag([s.rotation_prior] * 3 + [s.translation_prior] * 3)
        for k, scale in enumerate(s.scales):
            idx = np.flatnonzero(active)
            if not len(idx):
                break
            camera_points, normals = self._contours(models, idx, R, t, K)  # (n, P, 3), (n, P, 2)
            image_points = to_pixels(camera_points.reshape(-1, 3), K).reshape(*normals.shape)
            if k == 0:
                nearer = t[:, 2][None, :] < t[:, 2][:, None]  # (N, N): [i, j] j before i
                occluders = [list(image_points[row]) for row in nearer]
            if k == 0 or k in s.histogram_refresh or scale != s.scales[k - 1]:
                for j, i in enumerate(idx):
                    outline = image_points[j]
                    regions[i] = _take(image, outline, normals[j], occluders[i], regions[i], s)
            on_image = np.array([regions[i] is not None for i in idx], bool)
            active[idx[~on_image]] = False
            idx, camera_points = idx[on_image], camera_points[on_image]
            image_points, normals = image_points[on_image], normals[on_image]
            if not len(idx):
                break
            stepping = [regions[i] for i in idx]
            mean, variance = _line_crossings(stepping, image_points, normals, scale, s)
            keep = np.isfinite(mean)
            quality[idx] = np.sum(keep & (np.abs(np.where(keep, mean, 0.0)) <= FIT_PX), 1)
            quality[idx] /= mean.shape[1]
            enough = keep.sum(axis=1) >= 6
            active[idx[~enough]] = False
            idx, keep = idx[enough], keep[enough]
            if not len(idx):
                break
            mean, variance = np.where(keep, mean[enough], 0.0), variance[enough]
            weight = _line_weights(mean, variance, keep, scale, s.robust)
            hessian, gradient = _line_terms(
                camera_points[enough], normals[enough], t[idx], mean, weight, K
            )
            hessian += prior
            if anchors is not None:
                keypoint_hessian, keypoint_gradient = anchors.rotation_terms(
                    idx, R, t, K, s.keypoint_robust
                )
                hessian[:, :3, :3] += keypoint_hessian
                gradient[:, :3] += keypoint_gradient
            step = np.linalg.solve(hessian, gradient[..., None])[..., 0]  # (n, 6)
            for j, i in enumerate(idx):
                R[i] = cv2.Rodrigues(step[j, :3])[0] @ R[i]
            t[idx] += step[:, 3:]
        return quality

    def _contours(
        self, models: list[ContourModel], idx: np.ndarray, R: np.ndarray, t: np.ndarray, K
    ) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame contour points (n, P, 3) mm of objects ``idx`` at their poses, from
        each one's nearest view, and their image normals (n, P, 2)."""
        points, normals = [], []
        for i in idx:
            model = models[i]
            view = model.nearest_view(R[i], t[i])
            points.append(model.points[view] @ R[i].T + t[i])
            normals.append(model.normals[view] @ R[i].T)
        points, normals = np.stack(points), np.stack(normals)
        image_normals = _image_normals(normals.reshape(-1, 3), points.reshape(-1, 3), K)
        return points, image_normals.reshape(len(idx), -1, 2)


@dataclass(frozen=True)
class _Keypoints:
    """Detections' 2D keypoints as a term of the steps.

    Attributes:
        control_points: (N, 9, 3) mm, model frame.
        pixels: (N, 9, 2) px, the network's projections of them.
        weight: (N,) 1/px^2 (0 for an object without control points).
    """

    control_points: np.ndarray
    pixels: np.ndarray
    weight: np.ndarray

    def rotation_terms(
        self, idx: np.ndarray, R: np.ndarray, t: np.ndarray, K: np.ndarray, robust: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Gauss-Newton Hessian (n, 3, 3) and gradient (n, 3) over the rotation alone of
        the keypoints' reprojection error, Cauchy-weighted at scale ``robust`` px, for
        objects ``idx`` at poses R (N, 3, 3), t (N, 3) mm."""
        camera = np.einsum("nij,nkj->nki", R[idx], self.control_points[idx]) + t[idx, None]
        points = camera.reshape(-1, 3)
        residual = self.pixels[idx].reshape(-1, 2) - to_pixels(points, K)  # (n*count, 2)
        count = self.control_points.shape[1]  # control points per object
        levers = np.repeat(t[idx], count, axis=0)
        J = np.stack(
            [
                _jacobian(points, levers, np.tile(axis, (len(points), 1)), K)[:, :3]
                for axis in np.eye(2)
            ],
            axis=1,
        )  # (n*count, 2, 3)
        distance = np.linalg.norm(residual, axis=1)
        weight = np.repeat(self.weight[idx], count) / (1 + (distance / robust) ** 2)
        hessian = np.einsum("kai,k,kaj->kij", J, weight, J).reshape(len(idx), count, 3, 3)
        gradient = np.einsum("kai,k,ka->ki", J, weight, residual).reshape(len(idx), count, 3)
        return hessian.sum(axis=1), gradient.sum(axis=1)


@dataclass(frozen=True)
class _Crop:
    """The part of an image around one object that its colour statistics come from.

    Attributes:
        low: (2,) int px, the crop's top-left corner (x, y) in the image.
        bins: (h, w) int32 colour bin of each crop pixel.
        ignored: (h, w) bool, the pixels of nearer objects.
    """

    low: np.ndarray
    bins: np.ndarray
    ignored: np.ndarray

    @classmethod
    def around(
        cls,
        image: np.ndarray,
        outline: np.ndarray,
        occluders: list[np.ndarray],
        settings: RegionSettings,
    ) -> _Crop | None:
        """The crop that ``outline`` (P, 2) px needs; None when it is (almost) off the image."""
        low, high = _bounds(outline, image.shape[:2], settings, CROP_SLACK_PX)
        if np.any(high - low < 8):
            return None
        crop = image[low[1] : high[1], low[0] : high[0]]
        ignored = _fill(crop.shape[:2], [o - low for o in occluders]).astype(bool)
        return cls(low, _colour_bins(crop), ignored)

    def holds(
        self, outline: np.ndarray, image_shape: tuple[int, ...], settings: RegionSettings
    ) -> bool:
        """Whether this crop covers all that ``outline`` (P, 2) px needs (no slack)."""
        low, high = _bounds(outline, image_shape[:2], settings, 0)
        return bool(np.all(low >= self.low) and np.all(high <= self.low + self.bins.shape[::-1]))


def _bounds(
    outline: np.ndarray, image_shape: tuple[int, int], settings: RegionSettings, slack: float
) -> tuple[np.ndarray, np.ndarray]:
    """(2,) int top-left and (2,) int bottom-right (exclusive) px of the image part that
    ``outline`` (P, 2) px needs: the lines' reach and the histograms' ring, and ``slack``
    px of room for the pose to move."""
    height, width = image_shape
    margin = max(settings.ring, settings.segments * max(settings.scales) / 2) + slack
    low = np.maximum(np.floor(outline.min(axis=0) - margin), 0).astype(int)
    high = np.minimum(np.ceil(outline.max(axis=0) + margin), [width, height]).astype(int)
    return low, high


@dataclass
class _Region:
    """Colour statistics of one object's surroundings and the pixels to ignore.

    Attributes:
        crop: the _Crop they were taken in (kept for the next take while it suffices).
        probability_map: (h, w) float32 P(foreground | colour) of each crop pixel, 0.5
            on pixels of nearer objects.
    """

    crop: _Crop
    probability_map: np.ndarray

    @classmethod
    def around(
        cls, crop: _Crop, outline: np.ndarray, normals: np.ndarray, settings: RegionSettings
    ) -> _Region | None:
        """Colour histograms along the lines, 1..ring px inside ``outline`` (keeping only
        pixels within it: lines across thin parts would reach the background) and outside
        it (keeping only pixels outside); None when too few pixels."""
        bins, ignored, low = crop.bins, crop.ignored, crop.low
        height, width = bins.shape
        inside = _fill(bins.shape, [outline - low]).ravel() > 0
        size = 1 << (3 * HISTOGRAM_BITS)
        steps = np.arange(1, settings.ring + 1, dtype=np.float64)
        offsets = np.concatenate([-steps, steps])  # inside first, then outside
        outside = offsets > 0
        x = np.rint((outline[:, 0] - low[0])[:, None] + offsets * normals[:, 0, None])
        y = np.rint((outline[:, 1] - low[1])[:, None] + offsets * normals[:, 1, None])
        x, y = x.astype(np.intp), y.astype(np.intp)  # (P, 2 ring)
        on_crop = (x >= 0) & (y >= 0) & (x < width) & (y < height)
        pixel = np.where(on_crop, y * width + x, 0)  # flat crop index of each sample
        keep = on_crop & (inside[pixel] != outside) & ~ignored.ravel()[pixel]
        seen = bins.ravel()[pixel[keep]]
        counts = np.bincount(
            seen + size * np.broadcast_to(outside, keep.shape)[keep], minlength=2 * size
        )
        fg, bg = counts[:size], counts[size:]
        fg_count, bg_count = fg.sum(), bg.sum()
        if fg_count < 20 or bg_count < 20:
            return None
        table = _foreground_table(fg, bg, fg_count, bg_count, seen, settings.histogram_prior)
        probability_map = table[bins]
        probability_map[ignored] = 0.5
        return cls(crop, probability_map)

    def foreground_probability(
        self, points: np.ndarray, normals: np.ndarray, offsets: np.ndarray
    ) -> np.ndarray:
        """(P, M) P(foreground) at ``offsets`` (M,) px along each line (points, normals:
        (P, 2)), bilinear between pixels; 0.5 (no information) off the crop and on
        ignored pixels."""
        low = self.crop.low
        map_x = (points[:, 0, None] + offsets * normals[:, 0, None] - low[0]).astype(np.float32)
        map_y = (points[:, 1, None] + offsets * normals[:, 1, None] - low[1]).astype(np.float32)
        return cv2.remap(
            self.probability_map, map_x, map_y, cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT, borderValue=0.5,
        ).astype(np.float64)  # fmt: skip


def _foreground_table(
    fg: np.ndarray,
    bg: np.ndarray,
    fg_count: np.integer,
    bg_count: np.integer,
    seen: np.ndarray,
    prior: float,
) -> np.ndarray:
    """(B,) float32 P(foreground | colour bin) from the two histograms' counts (B,), whose
    sums are ``fg_count`` and ``bg_count``, with ``prior`` added to every bin of both.
    Only the bins ``seen`` (S,) by either histogram (repeats allowed) are worked out;
    every other bin holds the value of a bin neither saw. (Per bin, not per crop pixel:
    the samples are a few thousand, a crop holds about as many pixels as there are bins.)"""
    prior = np.float32(prior)
    fg_total = np.float32(fg_count + prior * len(fg))
    bg_total = np.float32(bg_count + prior * len(bg))

    def share(fg_counts: np.ndarray, bg_counts: np.ndarray) -> np.ndarray:
        fg_share = (fg_counts.astype(np.float32) + prior) / fg_total
        bg_share = (bg_counts.astype(np.float32) + prior) / bg_total
        return (fg_share + np.float32(1e-6)) / (fg_share + bg_share + np.float32(2e-6))

    table = np.full(len(fg), share(np.zeros(1, fg.dtype), np.zeros(1, bg.dtype))[0])
    table[seen] = share(fg[seen], bg[seen])
    return table


def _line_crossings(
    regions: list[_Region],
    image_points: np.ndarray,
    normals: np.ndarray,
    scale: float,
    settings: RegionSettings,
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and variance (n, P) px of where each of n objects' P lines, at ``image_points``
    (n, P, 2) px along ``normals`` (n, P, 2), crosses the image's contour (``_crossings``;
    NaN mean where a line tells nothing), with segments of ``scale`` px."""
    offsets = (np.arange(settings.segments) - (settings.segments - 1) / 2) * scale
    foreground = np.stack([
        region.foreground_probability(points, line_normals, offsets)
        for region, points, line_normals in zip(regions, image_points, normals, strict=True)
    ])  # (n, P, M)  # fmt: skip
    mean, variance = _crossings(foreground.reshape(-1, len(offsets)), offsets, scale, settings)
    return mean.reshape(len(regions), -1), variance.reshape(len(regions), -1)


def _line_weights(
    mean: np.ndarray, variance: np.ndarray, keep: np.ndarray, scale: float, robust: float
) -> np.ndarray:
    """(n, P) weight of each line's crossing (mean, variance: (n, P) px) in a step: its
    inverse variance (at least one segment's), Cauchy-weighted at ``robust`` segments
    (0: not), 0 where ``keep`` is False."""
    weight = np.where(keep, 1.0 / (variance + scale**2), 0.0)
    return weight / (1.0 + (mean / (robust * scale)) ** 2) if robust > 0 else weight


def _line_terms(
    camera_points: np.ndarray,
    normals: np.ndarray,
    t: np.ndarray,
    mean: np.ndarray,
    weight: np.ndarray,
    K: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Newton Hessian (n, 6, 6) and gradient (n, 6) of n objects' lines: contour
    points (n, P, 3) mm with image normals (n, P, 2), objects at t (n, 3) mm, crossings
    ``mean`` (n, P) px weighted by ``weight`` (n, P)."""
    J = _jacobian(
        camera_points.reshape(-1, 3),
        np.repeat(t, mean.shape[1], axis=0),
        normals.reshape(-1, 2),
        K,
    ).reshape(*mean.shape, 6)
    return np.einsum("npi,np,npj->nij", J, weight, J), np.einsum("npi,np->ni", J, weight * mean)


def _take(
    image: np.ndarray,
    outline: np.ndarray,
    normals: np.ndarray,
    occluders: list[np.ndarray],
    previous: _Region | None,
    settings: RegionSettings,
) -> _Region | None:
    """The colour statistics around ``outline`` (P, 2) px with ``normals`` (P, 2), in the
    previous take's crop while that still covers the outline's needs; None when off the
    image or too few pixels."""
    if previous is not None and previous.crop.holds(outline, image.shape, settings):
        crop = previous.crop
    else:
        crop = _Crop.around(image, outline, occluders, settings)
    return _Region.around(crop, outline, normals, settings) if crop is not None else None


def _fill(shape: tuple[int, int], polygons: list[np.ndarray]) -> np.ndarray:
    """(H, W) uint8 mask, 255 inside any of ``polygons`` (each (P, 2) px)."""
    mask = np.zeros(shape, np.uint8)
    if polygons:
        cv2.fillPoly(mask, [np.round(p * 16).astype(np.int32) for p in polygons], 255, shift=4)
    return mask


def _colour_bins(bgr: np.ndarray) -> np.ndarray:
    """Histogram bin of each pixel (..., 3) uint8 -> (...) int32."""
    q = (bgr >> (8 - HISTOGRAM_BITS)).astype(np.int32)
    return (q[..., 0] << (2 * HISTOGRAM_BITS)) | (q[..., 1] << HISTOGRAM_BITS) | q[..., 2]


def _image_normals(normals: np.ndarray, camera_points: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(P, 2) unit image directions of 3D normals (P, 3) at ``camera_points`` (P, 3) mm."""
    tip = to_pixels(camera_points + normals, K) - to_pixels(camera_points, K)
    return tip / np.maximum(np.linalg.norm(tip, axis=1, keepdims=True), 1e-9)


def _crossings(
    foreground: np.ndarray, offsets: np.ndarray, scale: float, settings: RegionSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Mean (P,) and variance (P,) px of where each line's contour lies, along its normal.

    Candidates sit halfway between samples; each one's likelihood is the product over
    the samples of P(colour | side), the side given by a smoothed step at the candidate.
    NaN where a line tells nothing (every sample uninformative).
    """
    candidates = (offsets[:-1] + offsets[1:]) / 2
    x = (offsets[:, None] - candidates[None, :]) / scale  # (M, D) segments from the step
    inside = 0.5 - settings.step_contrast * np.tanh(x / (2 * settings.slope))
    # P(colour | side) = inside p + (1 - inside)(1 - p) = rest + rise p; each factor is at
    # least 0.5 - step_contrast, so the float64 product over the samples cannot underflow
    rest, rise = 1 - inside, 2 * inside - 1
    likelihood = np.ones((len(foreground), len(candidates)))  # (P, D)
    factor = np.empty_like(likelihood)
    for m, sample in enumerate(foreground.T):  # over the M samples, each pass (P, D) wide
        np.multiply(sample[:, None], rise[m], out=factor)
        factor += rest[m]
        likelihood *= factor
    posterior = likelihood / likelihood.sum(axis=1, keepdims=True)
    mean = posterior @ candidates
    variance = posterior @ candidates**2 - mean**2
    informative = np.any(np.abs(foreground - 0.5) > 1e-6, axis=1)
    return np.where(informative, mean, np.nan), variance


def _jacobian(
    camera_points: np.ndarray, t: np.ndarray, normals: np.ndarray, K: np.ndarray
) -> np.ndarray:
    """(P, 6) d(normal . projection) / d(rotation (3,) rad about the object's origin,
    translation (3,) mm), all in the camera frame."""
    x, y, z = camera_points.T
    nx, ny = normals[:, 0] * K[0, 0] / z, normals[:, 1] * K[1, 1] / z
    # d(n . u) / dX for u = (fx x / z + cx, fy y / z + cy): (nx', ny', -(nx' x + ny' y) / z)
    along = np.column_stack([nx, ny, -(nx * x + ny * y) / z])  # (P, 3)
    ax, ay, az = (camera_points - t).T  # the lever arm from the rotation centre
    rotation = np.column_stack([
        ay * along[:, 2] - az * along[:, 1],
        az * along[:, 0] - ax * along[:, 2],
        ax * along[:, 1] - ay * along[:, 0],
    ])  # arm x along  # fmt: skip
    return np.hstack([rotation, along])
