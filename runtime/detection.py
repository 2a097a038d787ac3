"""The result of the pipeline for one detected object."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Detection:
    """One detected object in an image.

    Attributes:
        class_id: index into the model's classes.
        obj_id: BOP object id.
        name: class name.
        score: class-specific confidence in [0, 1].
        keypoints: (9, 2) float64 px in the original image (order in ``keypoints.py``).
        R: (3, 3) rotation model -> camera (identity when ``pose_ok`` is False).
        t: (3,) mm translation model -> camera (zeros when ``pose_ok`` is False).
        box: (4,) float64 x0, y0, x1, y1 px spanned by the keypoints.
        pose_ok: whether PnP found a plausible pose.
        track_id: the object's track when tracking (``tracking.Tracker``), else None.
        fit: after region refinement, the share in [0, 1] of the object's outline points
            whose image contour lies within 1.5 px of them (``region.FIT_PX``): how well
            the refined pose agrees with the image; None where it was not refined. Lines
            over a textureless surround tell little and count as fitting, so a high fit
            is necessary for a good pose, not proof of one.
    """

    class_id: int
    obj_id: int
    name: str
    score: float
    keypoints: np.ndarray
    R: np.ndarray
    t: np.ndarray
    box: np.ndarray
    pose_ok: bool
    track_id: int | None = None
    fit: float | None = None

    def to_json(self) -> dict:
        """A JSON-serialisable dict (lists of floats; R row-major); ``track_id`` only
        when tracking, ``fit`` only where region refinement ran."""
        fields = {
            "class_id": int(self.class_id),
            "obj_id": int(self.obj_id),
            "name": self.name,
            "score": float(self.score),
            "keypoints": np.round(self.keypoints, 3).tolist(),
            "box": np.round(self.box, 3).tolist(),
            "pose_ok": bool(self.pose_ok),
            "R": self.R.tolist() if self.pose_ok else None,
            "t": self.t.tolist() if self.pose_ok else None,
        }
        if self.track_id is not None:
            fields["track_id"] = int(self.track_id)
        if self.fit is not None:
            fields["fit"] = round(float(self.fit), 4)
        return fields
