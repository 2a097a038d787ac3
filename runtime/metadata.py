"""JSON types and shapes of the bislim6d metadata fields (docs/model_format.md).

``parse_field(key, value)`` turns the JSON value of one metadata key into what
``contract.ModelSpec`` holds, or raises ``FieldError`` saying what the key must be. Value
ranges and the consistency between fields are ``ModelSpec.validate``'s; this module only
makes sure that every value has the JSON type and nesting its key calls for (numbers are
JSON numbers, never strings or booleans; arrays are rectangular).
"""

from __future__ import annotations

import json
from collections.abc import Callable

import numpy as np

from .jsonio import number_array


class FieldError(ValueError):
    """A metadata value of the wrong JSON type or shape; the message says what it must be."""


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _list_of(value: object, accept: Callable[[object], bool], what: str) -> list:
    if not isinstance(value, list) or not all(accept(v) for v in value):
        raise FieldError(f"must be a list of {what}")
    return value


def _number_array(value: object, ndim: int, what: str) -> np.ndarray:
    """A rectangular float64 array of ``ndim`` dimensions from nested lists of JSON numbers."""
    array = number_array(value)
    if array is None or array.ndim != ndim:
        raise FieldError(f"must be {what} of numbers (rectangular, in float range)")
    return array


def _names(value: object) -> list[str]:
    return _list_of(value, lambda v: isinstance(v, str) and v.strip() != "", "non-empty strings")


def _ints(value: object) -> list[int]:
    return _list_of(value, _is_int, "integers")


def _bools(value: object) -> list[bool]:
    return _list_of(value, lambda v: isinstance(v, bool), "true/false values")


def _input_size(value: object) -> tuple[int, int]:
    if not isinstance(value, list) or len(value) != 2 or not all(_is_int(v) for v in value):
        raise FieldError("must be [H, W], two integers")
    return value[0], value[1]


def _strides(value: object) -> list[int]:
    if not isinstance(value, list) or not value or not all(_is_int(v) for v in value):
        raise FieldError("must be a non-empty list of integers")
    return value


def _anchors(value: object) -> list[list[tuple[float, float]]] | None:
    if value is None:
        return None
    what = "null or, per stride, a non-empty list of [w, h] pairs"
    if not isinstance(value, list) or not value:
        raise FieldError(f"must be {what}")
    levels = []
    for level in value:
        if not isinstance(level, list) or not level:
            raise FieldError(f"must be {what}")
        pairs = _number_array(level, 2, what)
        if pairs.shape[1] != 2:
            raise FieldError(f"must be {what}")
        levels.append([(float(w), float(h)) for w, h in pairs])
    return levels


def _pad_value(value: object) -> int:
    if not _is_int(value):
        raise FieldError("must be an integer 0..255")
    return value


def _camera_matrix(value: object) -> np.ndarray | None:
    if value is None:
        return None
    matrix = _number_array(value, 2, "null or a 3x3 list")
    if matrix.shape != (3, 3):
        raise FieldError("must be null or a 3x3 list of numbers")
    return matrix


def _training(value: object) -> dict:
    if not isinstance(value, dict):
        raise FieldError("must be a JSON object")
    return value


def _conf_threshold(value: object) -> float | None:
    if value is None:
        return None
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise FieldError("must be null or a number from 0 to 1")
    return float(value)


def _max_per_class(value: object) -> int | None:
    if value is None:
        return None
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise FieldError("must be null or an integer >= 1")
    return value


def _text(value: object) -> str:
    if not isinstance(value, str):
        raise FieldError("must be a string")
    return value


_PARSERS: dict[str, Callable[[object], object]] = {
    "class_names": _names,
    "obj_ids": _ints,
    "keypoints_3d": lambda v: _number_array(v, 3, "a (C, 9, 3) list"),
    "diameters": lambda v: _number_array(v, 1, "a list"),
    "symmetric": _bools,
    "keypoint_order": _text,
    "input_size": _input_size,
    "strides": _strides,
    "anchors": _anchors,
    "pad_value": _pad_value,
    "camera_matrix": _camera_matrix,
    "training": _training,
    "direct_pose": lambda v: None if v is None else _text(v),
    "conf_threshold": _conf_threshold,
    "max_per_class": _max_per_class,
    "refine": lambda v: None if v is None else _text(v),
}
FIELDS = tuple(_PARSERS)  # in a fixed order, so the first bad field reported is always the same


def parse_field(key: str, value: object) -> object:
    """The typed value of metadata field ``key`` (one of ``FIELDS``); FieldError otherwise."""
    try:
        return _PARSERS[key](value)
    except FieldError as exc:
        raise FieldError(f"{exc}, got {short_json(value)}") from None


def short_json(value: object, limit: int = 60) -> str:
    """A JSON value as text for an error message, cut to ``limit`` characters."""
    try:
        text = json.dumps(value)
    except (RecursionError, TypeError, ValueError):
        text = type(value).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."
