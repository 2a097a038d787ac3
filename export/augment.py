"""Geometry-consistent augmentation for keypoint training (Hartley and Zisserman, Multiple
View Geometry: a camera rotated about its centre maps its image by K R K^-1).

The image is warped by one homography that composes a rotation of the camera about its
centre (in-plane about the optical axis, optionally tilted about the x and y axes), a
zoom/shift about the principal point and the letterbox into the network input. A camera
rotated about its centre sees every scene point moved by the homography K Rc K^-1, so the
pose and intrinsics updated with it make the target keypoints the exact projections of
the 3D control points into the warped image:

    Rc = Rz(a) Rx(b) Ry(c),   R' = Rc R,   t' = Rc t,   K' = A K,   H = A K Rc K^-1

(A: the 2D similarity of zoom, shift and letterbox). A tilt shows the real photos' objects
in new image positions with the perspective they would have there. Images are never
mirrored, which would change the object's handedness. Photometric changes (HSV, blur,
noise) and occluders cut from real photos that always overlap an object come after the
warp.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from bislim6d.runtime.letterbox import Letterbox


@dataclass
class AugmentConfig:
    """Ranges and probabilities of each augmentation (0 disables a term)."""

    rotation_deg: float = 15.0  # in-plane roll about the optical axis
    tilt_deg: float = 0.0  # camera rotation about its x and y axes (pan/tilt)
    scale: tuple[float, float] = (0.75, 1.35)
    shift: float = 0.15  # fraction of the image size
    hsv: tuple[float, float, float] = (0.015, 0.6, 0.4)
    blur_p: float = 0.2
    noise_p: float = 0.3
    noise_sigma: float = 6.0
    occluder_p: float = 0.5
    occluder_size: tuple[float, float] = (0.2, 0.6)  # fraction of the object's box side


def rotation_about(axis: int, angle_rad: float) -> np.ndarray:
    """(3, 3) rotation by ``angle_rad`` about camera axis 0 (x), 1 (y) or 2 (z, optical)."""
    return cv2.Rodrigues(angle_rad * np.eye(3)[axis])[0]


def letterbox_matrix(image_hw: tuple[int, int], input_hw: tuple[int, int]) -> np.ndarray:
    """(3, 3) map of original pixels to letterboxed input pixels.

    The same mapping as the runtime's ``Letterbox.to_input`` (half-pixel aligned resize,
    centred integer padding), so training targets and inference agree to the sub-pixel.
    """
    box = Letterbox.fit(image_hw, input_hw)
    (sx, sy), (ox, oy) = box.scale_xy, box.offset_xy
    return np.array([[sx, 0, 0.5 * sx - 0.5 + ox], [0, sy, 0.5 * sy - 0.5 + oy], [0, 0, 1.0]])


def zoom_shift_matrix(center: np.ndarray, scale: float, shift_px: np.ndarray) -> np.ndarray:
    """(3, 3) zoom by ``scale`` about ``center`` (2,) px, then shift by ``shift_px`` (2,)."""
    return np.array(
        [
            [scale, 0, (1 - scale) * center[0] + shift_px[0]],
            [0, scale, (1 - scale) * center[1] + shift_px[1]],
            [0, 0, 1.0],
        ]
    )


@dataclass
class Warp:
    """A sampled geometric augmentation.

    Attributes:
        homography: (3, 3) original image px -> network input px.
        rotation: (3, 3) camera rotation Rc applied to the poses.
        K: (3, 3) intrinsics of the warped image.
    """

    homography: np.ndarray
    rotation: np.ndarray
    K: np.ndarray

    def shifted(self, offset: np.ndarray) -> Warp:
        """The same warp with the output window moved by ``offset`` (2,) px (a crop)."""
        T = np.array([[1.0, 0, -offset[0]], [0, 1, -offset[1]], [0, 0, 1]])
        return Warp(T @ self.homography, self.rotation, T @ self.K)


def crop_offset(
    rng: np.random.Generator,
    centres: np.ndarray,
    input_hw: tuple[int, int],
    crop_hw: tuple[int, int],
    margin: int = 16,
) -> np.ndarray:
    """Top-left corner (2,) px of a ``crop_hw`` window inside the ``input_hw`` input.

    The window holds, ``margin`` px inside its border, the centre of one object drawn at
    random from ``centres`` (M, 2) px that lie in the input; anywhere if there is none.
    Integer offsets: the window is cut from the input's pixel grid without resampling.
    """
    (H, W), (h, w) = input_hw, crop_hw
    room = np.array([W - w, H - h], float)
    inside = centres[((centres >= 0) & (centres < [W, H])).all(axis=1)]
    if len(inside) == 0:
        return np.floor(rng.uniform(0, room + 1))
    centre = inside[rng.integers(len(inside))]
    low = np.clip(centre - [w - margin, h - margin], 0, room)
    high = np.clip(centre - margin, 0, room)
    return np.floor(rng.uniform(low, np.maximum(high, low) + 1)).clip(0, room)


def sample_warp(
    rng: np.random.Generator | None,
    K: np.ndarray,
    image_hw: tuple[int, int],
    input_hw: tuple[int, int],
    cfg: AugmentConfig | None,
) -> Warp:
    """Draw a warp; with ``rng`` or ``cfg`` None, the plain letterbox."""
    letterbox = letterbox_matrix(image_hw, input_hw)
    if rng is None or cfg is None:
        return Warp(letterbox, np.eye(3), letterbox @ K)
    Rc = rotation_about(2, np.deg2rad(rng.uniform(-cfg.rotation_deg, cfg.rotation_deg)))
    scale = float(np.exp(rng.uniform(*np.log(cfg.scale))))
    h, w = image_hw
    shift = rng.uniform(-cfg.shift, cfg.shift, size=2) * np.array([w, h])
    if cfg.tilt_deg > 0:  # drawn last: configs without tilt keep their exact warps
        tilt_x, tilt_y = np.deg2rad(rng.uniform(-cfg.tilt_deg, cfg.tilt_deg, size=2))
        Rc = Rc @ rotation_about(0, tilt_x) @ rotation_about(1, tilt_y)
    A = letterbox @ zoom_shift_matrix(K[:2, 2], scale, shift)
    K_new = A @ K
    return Warp(A @ K @ Rc @ np.linalg.inv(K), Rc, K_new)


def apply_warp(image: np.ndarray, warp: Warp, input_hw: tuple[int, int], pad: int) -> np.ndarray:
    """Warp a (h, w, 3) uint8 image into the (H, W, 3) network input."""
    H, W = input_hw
    return cv2.warpPerspective(
        image,
        warp.homography,
        (W, H),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=(pad, pad, pad),
    )


def augment_hsv(image: np.ndarray, rng: np.random.Generator, gains: tuple[float, ...]) -> None:
    """Random hue/saturation/value gains, in place on a BGR uint8 image."""
    g = rng.uniform(-1, 1, 3) * np.asarray(gains) + 1
    hue, sat, val = cv2.split(cv2.cvtColor(image, cv2.COLOR_BGR2HSV))
    x = np.arange(256, dtype=np.float32)
    lut_h = ((x * g[0]) % 180).astype(np.uint8)
    lut_s = np.clip(x * g[1], 0, 255).astype(np.uint8)
    lut_v = np.clip(x * g[2], 0, 255).astype(np.uint8)
    hsv = cv2.merge((cv2.LUT(hue, lut_h), cv2.LUT(sat, lut_s), cv2.LUT(val, lut_v)))
    cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR, dst=image)


def paste_occluders(
    image: np.ndarray,
    boxes: np.ndarray,
    photos: list[np.ndarray],
    rng: np.random.Generator,
    cfg: AugmentConfig,
) -> None:
    """Paste patches cut from real photos over objects, in place.

    Args:
        image: (H, W, 3) uint8 network input.
        boxes: (M, 4) x1, y1, x2, y2 px of the objects; each chosen occluder overlaps one.
        photos: BGR uint8 photos to cut occluders from.
    """
    H, W = image.shape[:2]
    for x1, y1, x2, y2 in boxes:
        if not photos or rng.random() >= cfg.occluder_p:
            continue
        side = max(x2 - x1, y2 - y1)
        ow, oh = (rng.uniform(*cfg.occluder_size, size=2) * side).astype(int) + 4
        cx, cy = rng.uniform(x1, x2), rng.uniform(y1, y2)  # centre inside the object's box
        px, py = int(cx - ow / 2), int(cy - oh / 2)
        ax1, ay1, ax2, ay2 = max(px, 0), max(py, 0), min(px + ow, W), min(py + oh, H)
        if ax2 <= ax1 or ay2 <= ay1:
            continue
        photo = photos[rng.integers(len(photos))]
        sy = rng.integers(0, max(photo.shape[0] - oh, 1))
        sx = rng.integers(0, max(photo.shape[1] - ow, 1))
        patch = cv2.resize(photo[sy : sy + oh, sx : sx + ow], (ow, oh))
        mask = np.zeros((oh, ow), np.uint8)
        if rng.random() < 0.5:
            mask[:] = 1
        else:
            cv2.ellipse(
                mask, (ow // 2, oh // 2), (ow // 2, oh // 2), rng.uniform(0, 180), 0, 360, 1, -1
            )
        region = (slice(ay1, ay2), slice(ax1, ax2))
        crop = (slice(ay1 - py, ay2 - py), slice(ax1 - px, ax2 - px))
        keep = mask[crop].astype(bool)
        image[region][keep] = patch[crop][keep]


def blur_and_noise(image: np.ndarray, rng: np.random.Generator, cfg: AugmentConfig) -> np.ndarray:
    """Random Gaussian blur and sensor noise on a uint8 image; returns the new image."""
    if rng.random() < cfg.blur_p:
        k = int(rng.choice([3, 5]))
        image = cv2.GaussianBlur(image, (k, k), 0)
    if rng.random() < cfg.noise_p:
        noise = rng.normal(0, cfg.noise_sigma, image.shape).astype(np.float32)
        image = np.clip(image.astype(np.float32) + noise, 0, 255).astype(np.uint8)
    return image
