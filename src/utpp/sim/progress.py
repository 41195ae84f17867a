"""Progress of long commands: a tqdm bar with the work done, rate and time left.

A :class:`Progress` counts units of work (``runs``, ``cells``, ``frames``) on a
:func:`tqdm.auto.tqdm` bar on stderr, ``label:  30%|###       | 12/40 [00:03<00:09,
3.10runs/s]`` on a terminal and a widget in a notebook. It appears only once the work has
taken ``delay`` (2 s), so short commands print nothing; it is drawn only on a terminal or in
a notebook, and never after :func:`set_quiet` (the command line's ``--quiet``), so redirected
output and logs stay clean.

The simulator reports the runs it finishes (:func:`runs_done`, the default ``progress``
callback of :func:`utpp.sim.simulate.simulate`, called once per compiled chunk of about half a
second); they are counted by the innermost active :func:`tracker` counting runs, if any.

tqdm is imported only for a bar that is drawn (it takes most of NumPy's import time, and the
command line imports this module for every command), and :mod:`tqdm.auto` only where it can
choose a notebook widget, in a process that has imported IPython.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator
from typing import IO, TYPE_CHECKING, Any

if TYPE_CHECKING:
    from tqdm.std import tqdm

__all__ = [
    "Progress",
    "begin",
    "compile_notice",
    "expect_runs",
    "runs_done",
    "set_quiet",
    "track",
    "tracker",
]

COMPILE_NOTICE = True
"""Say on stderr when the compiled loop of a case is being compiled (:func:`compile_notice`);
off with :func:`set_quiet`."""

DELAY = 2.0
"""Seconds [s] of work before a bar first appears (the default of :class:`Progress`)."""

_QUIET = False
_ACTIVE: list[Progress] = []


def _auto_class() -> type[tqdm]:
    """The bar class for ``sys.stderr``: :mod:`tqdm.auto`'s in a process that has imported
    IPython (a notebook widget when it runs in a kernel with ipywidgets), else tqdm's terminal
    bar, what :mod:`tqdm.auto` chooses there too (it looks for IPython in ``sys.modules``)."""
    if "IPython" in sys.modules:
        from tqdm.auto import tqdm as auto

        return auto
    return _terminal_class()


def _terminal_class() -> type[tqdm]:
    """tqdm's terminal bar, for a file or a terminal."""
    from tqdm.std import tqdm as terminal

    return terminal


def _notebook() -> bool:
    """tqdm.auto chose its notebook widget (an IPython kernel with ipywidgets). Outside a
    notebook its class is tqdm.asyncio's terminal bar, which is not tqdm.std's class itself
    either, so the test looks for the notebook class among its bases. Without IPython there
    is no notebook, and tqdm is not imported to say so."""
    if "IPython" not in sys.modules:
        return False
    return any(base.__module__ == "tqdm.notebook" for base in _auto_class().__mro__)


def set_quiet(quiet: bool) -> None:
    """Turn every progress bar off (True) or back on (False)."""
    global _QUIET
    _QUIET = bool(quiet)


def _visible(stream: IO[str]) -> bool:
    """A bar on ``stream`` is seen: it is a terminal, or it is the notebook's stderr."""
    isatty = getattr(stream, "isatty", None)
    if isatty is not None and isatty():
        return True
    return stream is sys.stderr and _notebook()


class Progress:
    """A progress bar of ``total`` units (None: unknown; the bar then shows the count and
    the rate only).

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
        Draw at all; default: when ``stream`` is a terminal (or a notebook's stderr). Never
        after :func:`set_quiet`.
    delay : float, optional
        Seconds [s] before the bar first appears; default :data:`DELAY`.
    interval : float
        Least seconds [s] between redraws.
    """

    def __init__(
        self,
        label: str,
        total: int | None = None,
        unit: str = "runs",
        *,
        stream: IO[str] | None = None,
        show: bool | None = None,
        delay: float | None = None,
        interval: float = 0.2,
    ) -> None:
        self.label, self.total, self.unit = label, total, unit
        self.stream = sys.stderr if stream is None else stream
        if show is None:
            show = _visible(self.stream)
        self.show = bool(show) and not _QUIET
        self.done = 0
        self.auto = False  # started by track(): ends itself at its total
        self._bar: tqdm | None = None
        if self.show:
            # a widget or a file
            kind = _auto_class() if self.stream is sys.stderr else _terminal_class()
            self._bar = kind(
                total=total,
                desc=label or None,
                unit=unit,
                file=self.stream,
                delay=float(DELAY if delay is None else delay),
                mininterval=float(interval),
                dynamic_ncols=True,
                leave=True,
            )

    def add(self, n: int = 1) -> None:
        """``n`` more units are done."""
        self.update(self.done + int(n))

    def update(self, done: int) -> None:
        """``done`` units are done in all."""
        step = int(done) - self.done
        self.done = int(done)
        if self._bar is not None and step:
            self._bar.update(step)

    def expect(self, more: int) -> None:
        """``more`` units are still to come: the total grows by them (from 0 if unknown)."""
        self.total = (self.total or 0) + int(more)
        bar = self._bar
        if bar is not None:
            bar.total = self.total
            if bar.last_print_t >= bar.start_t + bar.delay:  # drawn already: redraw it now
                bar.refresh()  # (before its delay, refresh() would draw a bar close() leaves)

    def close(self) -> None:
        """End the bar (with the final count, if it was shown)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@contextlib.contextmanager
def tracker(
    label: str, total: int | None = None, unit: str = "runs", **kwargs: Any
) -> Iterator[Progress]:
    """A :class:`Progress` that, while the ``with`` runs, also counts the runs the simulator
    reports (:func:`runs_done`) when ``unit`` is ``"runs"``."""
    bar = Progress(label, total, unit, **kwargs)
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


def _run_tracker() -> Progress | None:
    for bar in reversed(_ACTIVE):
        if bar.unit == "runs":
            return bar
    return None


def expect_runs(more: int) -> None:
    """A long computation announces ``more`` runs it is about to simulate: they are added to
    the total of the innermost active run tracker (if any), so its bar shows the fraction
    done and the time left although the command line did not know the count."""
    bar = _run_tracker()
    if bar is not None:
        bar.expect(more)


def runs_done(new: int, total: int) -> None:
    """Callback of :func:`utpp.sim.simulate.simulate`: ``new`` more of the ``total`` runs of one
    simulation are finished; counted by the innermost active run tracker, if any."""
    del total
    bar = _run_tracker()
    if bar is not None:
        bar.add(new)
        if bar.auto and bar.total is not None and bar.done >= bar.total:
            _ACTIVE.remove(bar)
            bar.close()


@contextlib.contextmanager
def compile_notice(what: str = "the closed loop of this case") -> Iterator[None]:
    """Say on stderr when numba compiles during the ``with``, and how long it took.

    A case's compiled loop is compiled on its first run only and then loaded from numba's
    on-disk cache (``utpp warmup`` compiles ahead): a first run that takes seconds says why,
    once, so that it does not look like a hang. Silent when nothing is compiled (the cache
    served it), after :func:`set_quiet` or with :data:`COMPILE_NOTICE` off.
    """
    if _QUIET or not COMPILE_NOTICE:
        yield
        return
    from numba.core import event  # numba is loaded by whoever compiles

    began: list[float] = []

    class Notice(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            if not began:
                began.append(time.perf_counter())
                print(
                    f"utpp: compiling {what}: its first run only, numba then caches it on "
                    "disk (utpp warmup compiles ahead)",
                    file=sys.stderr,
                    flush=True,
                )

        def on_end(self, ev: event.Event) -> None:
            pass

    with event.install_listener("numba:compile", Notice()):
        yield
    if began:
        seconds = time.perf_counter() - began[0]
        print(f"utpp: compiled in {seconds:.1f} s", file=sys.stderr, flush=True)
