"""Range checks of the runtime's options, shared by the Python API and the CLI.

Each returns the value in its canonical type or raises ``OptionError`` naming the option.
NaN and infinities are out of every range.
"""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np

from .errors import OptionError


def probability(name: str, value: object) -> float:
    """A finite real number in [0, 1] (a score or IoU threshold)."""
    if isinstance(value, bool) or not isinstance(value, Real) or not 0.0 <= value <= 1.0:
        raise OptionError(f"{name} must be a number from 0 to 1, got {value!r}")
    return float(value)


def non_negative(name: str, value: object, positive: bool = False) -> float:
    """A finite real number of at least 0 (above 0 with ``positive``)."""
    if (
        isinstance(value, bool)
        or not isinstance(value, Real)
        or not np.isfinite(value)
        or value < 0
        or (positive and value == 0)
    ):
        wanted = "above 0" if positive else "of at least 0"
        raise OptionError(f"{name} must be a finite number {wanted}, got {value!r}")
    return float(value)


def count(name: str, value: object, maximum: int | None = None) -> int:
    """An integer from 1 to ``maximum`` (no upper limit when None)."""
    if isinstance(value, bool) or not isinstance(value, Integral) or value < 1:
        raise OptionError(f"{name} must be an integer of at least 1, got {value!r}")
    if maximum is not None and value > maximum:
        raise OptionError(f"{name} must be at most {maximum}, got {value!r}")
    return int(value)


def optional_count(name: str, value: object, maximum: int | None = None) -> int | None:
    """None (no limit) or ``count(name, value, maximum)``."""
    return None if value is None else count(name, value, maximum)


def flag(name: str, value: object) -> bool:
    """A bool (numpy's included)."""
    if not isinstance(value, (bool, np.bool_)):
        raise OptionError(f"{name} must be True or False, got {value!r}")
    return bool(value)
