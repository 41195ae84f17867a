"""SIGINT as the command line handles it: counted, then raised as ``KeyboardInterrupt``.

Python's own handler raises ``KeyboardInterrupt`` where the main thread runs when the signal
arrives. Some C code that the commands call loses that exception: a SIGINT that lands in a
``write`` of the standard library's CSV writer (its ``write`` interrupted, ``EINTR``) runs the
handler, and the exception it raises never reaches the caller, so the command would finish
and exit 0. The command line's handler (:func:`count_interrupt`, installed by
:func:`utpp.cli.main` for the time of a command) also counts the signal, and a commit of a
result (:mod:`utpp.sim.output`) first asks :func:`received`: an interrupt that was lost on
the way is raised again there, before anything is moved into place. Without the command
line's handler (library use) the count stays 0 and nothing changes.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from types import FrameType

__all__ = ["count_interrupt", "counting", "received"]

_COUNT = [0]


def count_interrupt(signum: int, frame: FrameType | None) -> None:
    """The SIGINT handler of the command line: count the signal, raise ``KeyboardInterrupt``."""
    _COUNT[0] += 1
    raise KeyboardInterrupt


def received() -> int:
    """SIGINTs counted since :func:`counting` began (0 outside it)."""
    return _COUNT[0]


@contextlib.contextmanager
def counting() -> Iterator[None]:
    """Install :func:`count_interrupt` for the body (in the main thread; elsewhere, where no
    handler can be set, the body runs with the handler it has), with the count at 0."""
    _COUNT[0] = 0
    try:
        previous = signal.signal(signal.SIGINT, count_interrupt)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _COUNT[0] = 0
