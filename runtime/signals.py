"""Stopping a run cleanly on SIGINT (Ctrl-C) or SIGTERM.

Inside ``stop_on_signals()`` the first of these signals only records that a stop was
asked: the run finishes the image it is on, stops and closes its files. A second one
raises ``Interrupted`` at once (temporary files are still removed on the way out). Either
way the block ends with one line on stderr and ``SystemExit(128 + signal number)``: exit
code 130 for SIGINT, 143 for SIGTERM.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(BaseException):
    """Raised to stop a run now (a BaseException, like KeyboardInterrupt, so that no
    ``except Exception`` on the way swallows it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class StopRequest:
    """Whether a stop was asked, and by which signal (``signum``, None while running)."""

    def __init__(self) -> None:
        self.signum: int | None = None

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def check(self) -> None:
        """Raise ``Interrupted`` if a stop was asked (for loops that cannot just break)."""
        if self.signum is not None:
            raise Interrupted(self.signum)

    def handle(self, signum: int, frame: object) -> None:
        """Signal handler: record the first signal, raise on the second."""
        if self.signum is not None:
            raise Interrupted(signum)
        self.signum = signum


@contextmanager
def stop_on_signals(saved: str = "what was finished is saved") -> Iterator[StopRequest]:
    """Handle SIGINT and SIGTERM as stop requests for the duration of the block.

    Args:
        saved: what the closing line says about the outputs, e.g. where they are.

    Yields:
        The StopRequest that the block's loop checks after each item.

    Raises:
        SystemExit: 128 + the signal number, after the block, when a signal came.
    """
    stop = StopRequest()
    installed = threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, stop.handle) for s in SIGNALS} if installed else {}
    try:
        yield stop
    except Interrupted as exc:
        stop.signum = exc.signum
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if stop.signum is not None:
        name = signal.Signals(stop.signum).name
        print(f"Interrupted by {name}: stopped early; {saved}", file=sys.stderr, flush=True)
        raise SystemExit(128 + stop.signum)
