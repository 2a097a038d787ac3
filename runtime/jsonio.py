"""JSON and text files -> Python values, every failure one line naming its source.

The one JSON reader of the runtime (model metadata, camera files, BOP files): it turns
what ``json`` raises for malformed input (including ``RecursionError`` for deeply nested
documents and ``ValueError`` for integers of thousands of digits) and what reading a file
raises (missing, a folder, not UTF-8, unreadable) into the caller's error class.
``number_array`` is the one check that a JSON value holds numbers (never strings or
booleans, which numpy would silently convert).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .errors import Bislim6dError


def is_json_number(value: object) -> bool:
    """A JSON number: int or float, not bool (which Python counts as an int)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def number_array(value: object) -> np.ndarray | None:
    """Nested lists of JSON numbers as a float64 array (a bare number as a 0-d array).

    Returns:
        The array, or None when a leaf is not a number, the lists are ragged, or a number
        is beyond float64's range. NaN and infinities (``json`` reads ``NaN``,
        ``Infinity``) are kept: callers check finiteness.
    """
    pending = [value]
    while pending:  # iterative: nesting depth is bounded by json's, not by this stack
        item = pending.pop()
        if isinstance(item, list):
            pending.extend(item)
        elif not is_json_number(item):
            return None
    try:
        return np.array(value, np.float64)
    except (ValueError, OverflowError):
        return None


def parse_json(text: str, source: str, error: type[Bislim6dError]) -> object:
    """The value of a JSON text; ``error("SOURCE: ...")`` when it is not valid JSON."""
    try:
        return json.loads(text)
    except RecursionError:
        raise error(f"{source}: JSON nested too deeply") from None
    except ValueError as exc:  # JSONDecodeError, or an integer over Python's digit limit
        raise error(f"{source}: not valid JSON ({exc})") from None


def read_text_file(path: str | Path, error: type[Bislim6dError]) -> str:
    """The UTF-8 text of a file (a leading byte-order mark dropped); ``error("PATH: ...")``
    when it cannot be read."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise error(f"{path}: file not found") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, expected a file") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not UTF-8 text") from None
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from None


def read_json_file(path: str | Path, error: type[Bislim6dError]) -> object:
    """The value of a JSON file; ``error("PATH: ...")`` when it cannot be read or parsed."""
    return parse_json(read_text_file(path, error), str(path), error)
