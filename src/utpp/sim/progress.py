"""Progress of long commands on a terminal: work done, rate and time left, on one line.

A :class:`Progress` counts units of work (``runs``, ``cells``, ``frames``) and redraws one
line on stderr (``\\r``), ``label [#####-----] 12/40 runs  3.1 runs/s  9 s left``, at most
every 0.2 s and only once the work has taken ``delay`` (2 s): short commands print nothing.
It draws only when its stream is a terminal, and never after :func:`set_quiet` (the
command line's ``--quiet``), so redirected output and logs stay clean.

The simulator reports the runs it finishes (:func:`runs_done`, the default ``progress``
callback of :func:`utpp.sim.simulate.simulate`, called once per compiled chunk of about half a
second); they are counted by the innermost active :func:`tracker` counting runs, if any.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator
from typing import IO

__all__ = ["Progress", "begin", "format_line", "runs_done", "set_quiet", "track", "tracker"]

_QUIET = False
_ACTIVE: list[Progress] = []


def set_quiet(quiet: bool) -> None:
    """Turn every progress line off (True) or back on (False)."""
    global _QUIET
    _QUIET = bool(quiet)


def _duration(seconds: float) -> str:
    if seconds < 60.0:
        return f"{seconds:.0f} s"
    if seconds < 3600.0:
        return f"{seconds // 60:.0f} min {seconds % 60:02.0f} s"
    return f"{seconds // 3600:.0f} h {seconds % 3600 // 60:02.0f} min"


def format_line(
    label: str, done: int, total: int | None, unit: str, elapsed: float, width: int = 24
) -> str:
    """The progress line: ``label [bar] done/total unit  rate unit/s  T left`` (no bar and
    no time left without a total)."""
    rate = done / elapsed if elapsed > 0.0 else 0.0
    parts = [label] if label else []
    if total:
        filled = min(width, round(width * done / total))
        parts.append(f"[{'#' * filled}{'-' * (width - filled)}] {done}/{total} {unit}")
    else:
        parts.append(f"{done} {unit}")
    parts.append(f"{rate:.3g} {unit}/s" if rate > 0.0 else f"0 {unit}/s")
    if total and rate > 0.0 and done < total:
        parts.append(f"{_duration((total - done) / rate)} left")
    elif total and done >= total:
        parts.append(f"done in {_duration(elapsed)}")
    else:
        parts.append(f"{_duration(elapsed)}")
    return "  ".join(parts)


class Progress:
    """A one-line progress display of ``total`` units (None: unknown).

    Parameters
    ----------
    label : str
        What is running, e.g. ``"compare"``.
    total : int, optional
        Units to do.
    unit : str
        ``"runs"``, ``"cells"``, ``"frames"``.
    stream : file, optional
        Default ``sys.stderr``.
    show : bool, optional
        Draw at all; default: when ``stream`` is a terminal and not :func:`set_quiet`.
    delay : float
        Seconds [s] before the first line is drawn.
    interval : float
        Seconds [s] between redraws.
    """

    def __init__(
        self,
        label: str,
        total: int | None = None,
        unit: str = "runs",
        *,
        stream: IO[str] | None = None,
        show: bool | None = None,
        delay: float = 2.0,
        interval: float = 0.2,
    ) -> None:
        self.label, self.total, self.unit = label, total, unit
        self.stream = sys.stderr if stream is None else stream
        if show is None:
            isatty = getattr(self.stream, "isatty", None)
            show = bool(isatty and isatty()) and not _QUIET
        self.show = show and not _QUIET
        self.delay, self.interval = float(delay), float(interval)
        self.start = time.perf_counter()
        self.done = 0
        self._drawn = 0.0  # time of the last redraw; 0: never drawn
        self._width = 0
        self._drawn_done = -1
        self.auto = False  # started by track(): ends itself at its total

    def add(self, n: int = 1) -> None:
        """``n`` more units are done."""
        self.update(self.done + int(n))

    def update(self, done: int) -> None:
        """``done`` units are done in all."""
        self.done = int(done)
        if not self.show:
            return
        now = time.perf_counter()
        if now - self.start < self.delay or now - self._drawn < self.interval:
            return
        self._draw(now)

    def _draw(self, now: float) -> None:
        line = format_line(self.label, self.done, self.total, self.unit, now - self.start)
        pad = max(self._width - len(line), 0)
        self.stream.write("\r" + line + " " * pad)
        self.stream.flush()
        self._width = len(line)
        self._drawn = now
        self._drawn_done = self.done

    def close(self) -> None:
        """Draw the final count (if a line was drawn and the count changed since) and end
        the line."""
        if self.show and self._drawn:
            if self._drawn_done != self.done:
                self._draw(time.perf_counter())
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextlib.contextmanager
def tracker(
    label: str, total: int | None = None, unit: str = "runs", **kwargs: object
) -> Iterator[Progress]:
    """A :class:`Progress` that, while the ``with`` runs, also counts the runs the simulator
    reports (:func:`runs_done`) when ``unit`` is ``"runs"``."""
    bar = Progress(label, total, unit, **kwargs)  # type: ignore[arg-type]
    _ACTIVE.append(bar)
    try:
        yield bar
    finally:
        _ACTIVE.remove(bar)
        bar.close()


def track(label: str, total: int, unit: str = "runs") -> Progress:
    """Start a run tracker without a ``with``: it counts the simulator's runs like
    :func:`tracker` and ends itself once ``total`` runs are done (or at the next
    :func:`begin`)."""
    bar = Progress(label, total, unit)
    bar.auto = True
    _ACTIVE.append(bar)
    return bar


def begin(*, quiet: bool) -> None:
    """Start of a command: set :func:`set_quiet` and drop the trackers of :func:`track`
    left by an earlier command that failed before its runs were done."""
    set_quiet(quiet)
    for bar in [b for b in _ACTIVE if b.auto]:
        _ACTIVE.remove(bar)
        bar.close()


def runs_done(new: int, total: int) -> None:
    """Callback of :func:`utpp.sim.simulate.simulate`: ``new`` more of the ``total`` runs of one
    simulation are finished; counted by the innermost active run tracker, if any."""
    del total
    for bar in reversed(_ACTIVE):
        if bar.unit == "runs":
            bar.add(new)
            if bar.auto and bar.total is not None and bar.done >= bar.total:
                _ACTIVE.remove(bar)
                bar.close()
            return
