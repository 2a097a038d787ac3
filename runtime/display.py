"""One-line messages: file names with control characters and undecodable bytes escaped,
exceptions cut to one line."""

from __future__ import annotations

from pathlib import PurePath


def shown(path: str | PurePath) -> str:
    """``path`` as printable text: a name holding a newline, a tab or bytes that are not
    UTF-8 (kept by Python as surrogates) still fits on one line, escaped like ``repr``."""
    text = str(path).encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def one_line(exc: BaseException) -> str:
    """An exception's message on one line: the last line of OpenCV's several-line ones."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return lines[-1] if lines else type(exc).__name__
