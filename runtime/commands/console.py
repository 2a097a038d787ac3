"""What the commands print besides their results: progress, counts, problem lists
(and which errors make one input a problem rather than end the run).

The progress bar goes to stderr and is off when stderr is not a terminal; lines printed
while it runs (``--verbose``) go to stdout above it, so a log file never holds bar
fragments.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable

import click
import cv2
from tqdm import tqdm

from ..errors import Bislim6dError
from ..image import DEFAULT_MAX_PIXELS

# The commands report every unreadable image in their own line; OpenCV's log would repeat
# it in several lines of its own on stderr.
cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)

#: What a bad image can make the pipeline raise: that image is listed as failed and the
#: run goes on.
IMAGE_ERRORS = (cv2.error, ValueError, ArithmeticError, MemoryError, Bislim6dError)

MAX_PIXELS_OPTION = click.option(
    "--max-pixels",
    type=click.IntRange(1),
    default=DEFAULT_MAX_PIXELS,
    show_default=True,
    help="Refuse images of more pixels (width x height, read from the file's header "
    "before decoding).",
)


def progress(items: Iterable, desc: str, total: int | None = None, unit: str = "img") -> tqdm:
    """A progress bar over ``items`` on stderr, disabled when stderr is not a terminal."""
    return tqdm(items, total=total, unit=unit, desc=desc, file=sys.stderr, disable=None)


def echo_above(line: str) -> None:
    """Print a line to stdout without breaking a running progress bar."""
    tqdm.write(line, file=sys.stdout)


def count(n: int, noun: str) -> str:
    """``"1 image"``, ``"2 images"``."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def list_problems(title: str, lines: list[str]) -> None:
    """``title`` with the count, then one indented line each, on stderr (nothing if none)."""
    if lines:
        click.echo(f"{title} ({len(lines)}):", err=True)
        for line in lines:
            click.echo(f"  {line}", err=True)
