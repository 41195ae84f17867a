"""The one family of utpp's errors.

Every exception that utpp raises on purpose derives from :class:`UtppError`, so a caller (and
the command line, which turns a :class:`UtppError` into one line and exit code 2) can tell a
refused input from a bug. The bases also derive from the built-in exception that describes
them (``ValueError`` for bad values), so ``except ValueError`` keeps working.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "ConfigError",
    "InterruptedRun",
    "MapError",
    "OutputError",
    "ParameterError",
    "ResultFolderError",
    "RouteError",
    "TooLargeError",
    "UtppError",
    "UtppWarning",
    "one_line",
]


class UtppError(Exception):
    """Base of every error utpp raises on purpose (the command line exits with code 2)."""


class ConfigError(UtppError, ValueError):
    """An experiment file, an override or a parameter value that utpp refuses."""


class ParameterError(UtppError, ValueError):
    """A value that a public object or function refuses: a dataclass field out of range
    (checked in ``__post_init__``), an array of the wrong shape, a non-finite number."""


class MapError(UtppError, ValueError):
    """A map or road file (OpenDRIVE, CommonRoad, Lanelet2, waypoints) that cannot be used."""


class RouteError(MapError):
    """A route that does not exist in its map, or whose pieces do not join."""


class OutputError(UtppError):
    """An output path that cannot be written (or would overwrite what it must not).

    ``str(error)`` is ``"--out PATH: reason"``, one line; the command line prints it as
    ``utpp: error: ...`` and exits 2.

    Parameters
    ----------
    path : str or os.PathLike
        The output path as given.
    reason : str
        Why it cannot be written, e.g. ``"exists and is not a folder"``.
    flag : str
        The command-line option that named the path (default ``--out``).

    Attributes
    ----------
    path : Path
        The output path as given.
    reason : str
    """

    def __init__(self, path: str | os.PathLike[str], reason: str, *, flag: str = "--out"):
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{flag} {path}: {reason}")


class ResultFolderError(ConfigError):
    """A result folder that cannot be read back (report, animate, resume)."""


class InterruptedRun(UtppError, RuntimeError):
    """A long command stopped before it finished; what finished is kept.

    Attributes
    ----------
    keyboard : bool
        True when the user stopped it (Ctrl-C; the command line exits with code 130), False
        when it stopped for another reason, such as a lost worker (exit code 1).
    """

    keyboard: bool = True


class UtppWarning(UtppError, UserWarning):
    """Base of utpp's warnings (for instance a map's reported discontinuities)."""


class TooLargeError(UtppError, ValueError):
    """A simulation that would need more memory than the machine has available.

    ``str(error)`` is the estimate and ``"; use fewer runs or steps"``; a command gives its own
    options as the advice (``TooLargeError(error.estimate, error.kept, advice)``).

    Attributes
    ----------
    estimate : str
        What the simulation needs and what is available, without advice.
    kept : int
        Runs whose trajectories the simulation would keep (0: metrics only).
    fewer_trajectories : bool
        Whether keeping fewer trajectories (``--trajectories none``) would help; False for a
        user's controller, whose loop keeps every run's rows.
    """

    def __init__(
        self,
        estimate: str,
        kept: int = 0,
        advice: str = "use fewer runs or steps",
        *,
        fewer_trajectories: bool = True,
    ):
        self.estimate = estimate
        self.kept = kept
        self.fewer_trajectories = fewer_trajectories
        super().__init__(f"{estimate}; {advice}")


def one_line(exc: BaseException | str, limit: int = 160) -> str:
    """An error's message on one line (whitespace runs become one space), at most ``limit``
    characters (cut with ``...``); the exception's class name when it has no message."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."
