"""Errors the runtime raises for bad input: each names the file and the problem."""

from __future__ import annotations


class Bislim6dError(Exception):
    """Base class: a problem with the user's input that deserves one clear line."""


class ModelFormatError(Bislim6dError):
    """An ONNX file that is missing, unreadable, or not a bislim6d model."""


class CameraError(Bislim6dError):
    """Camera intrinsics that are missing or malformed."""


class DatasetError(Bislim6dError):
    """A BOP dataset, mesh or label file that is missing or malformed."""


class ImageReadError(Bislim6dError):
    """An image file that could not be decoded."""


class OptionError(Bislim6dError, ValueError):
    """An option value out of its range (a threshold that is NaN, a count below 1, ...)."""


class Bislim6dWarning(UserWarning):
    """Something the run works around (e.g. a model's default it cannot apply), said once."""


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (a library's, often long), or its type's name."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
