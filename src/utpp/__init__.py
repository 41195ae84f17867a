"""utpp: unscented-transform pure pursuit path tracking under uncertainty.

This module is the public API: every name of ``__all__`` is importable from ``utpp``; see the
README for a short example. The names load lazily (PEP 562): ``import utpp`` imports neither
numba nor matplotlib, and ``utpp.simulate`` imports the simulator on first use. Each name
lives in the module given by the table below, where its documentation is. ``__version__``,
the installed package's version, is read from its metadata on first use too
(:mod:`importlib.metadata` takes about a third of NumPy's import time to load).

Every module of the package imports this one first, before any of them imports numba: so
this is where the folder of numba's compile cache is chosen when numba has none
(:func:`_numba_cache_fallback`).
"""

from __future__ import annotations

import importlib
import os
import stat
import sys
from collections.abc import Callable, Mapping
from typing import Any

# name -> the module that defines it
_EXPORTS: dict[str, str] = {
    # errors
    "ConfigError": "utpp.errors",
    "InterruptedRun": "utpp.errors",
    "MapError": "utpp.errors",
    "OutputError": "utpp.errors",
    "ParameterError": "utpp.errors",
    "ResultFolderError": "utpp.errors",
    "RouteError": "utpp.errors",
    "UtppError": "utpp.errors",
    "UtppWarning": "utpp.errors",
    # frames
    "to_global": "utpp.frames",
    "to_vehicle": "utpp.frames",
    "wrap_angle": "utpp.frames",
    # roads
    "Circle": "utpp.roads",
    "CurveRoad": "utpp.roads.curve",
    "LaneCurve": "utpp.roads.curve",
    "Line": "utpp.roads",
    "Lookahead": "utpp.roads",
    "Polyline": "utpp.roads.curve",
    "Road": "utpp.roads",
    "read_opendrive": "utpp.roads.opendrive",
    # vehicles
    "Actuator": "utpp.vehicles.kinematic",
    "SpeedProfile": "utpp.vehicles.speed_profile",
    "Vehicle": "utpp.vehicles.kinematic",
    "exact_arc_update": "utpp.vehicles.kinematic",
    "paper_update": "utpp.vehicles.kinematic",
    # uncertainty
    "MeasurementNoise": "utpp.uncertainty.noise",
    "PaperNoise": "utpp.uncertainty.noise",
    "PoseCovariance": "utpp.uncertainty.unscented",
    "SigmaPoints": "utpp.uncertainty.unscented",
    "UkfParameters": "utpp.uncertainty.ukf",
    # controllers
    "ConfidencePurePursuit": "utpp.controllers.baselines",
    "MonteCarloPurePursuit": "utpp.controllers.baselines",
    "PurePursuit": "utpp.controllers",
    "Stanley": "utpp.controllers.baselines",
    "Steering": "utpp.controllers",
    "UnscentedPurePursuit": "utpp.controllers",
    # simulation
    "ExperimentConfig": "utpp.sim.config",
    "SimulationResult": "utpp.sim.simulate",
    "Tracker": "utpp.sim.tracker",
    "load_config": "utpp.sim.config",
    "parse_config": "utpp.sim.config",
    "run_config": "utpp.study.experiments",
    "simulate": "utpp.sim.simulate",
    # studies
    "Comparison": "utpp.study.compare",
    "Interval": "utpp.study.stats",
    "compare": "utpp.study.compare",
    "mean_ci": "utpp.study.stats",
    "paired_difference_ci": "utpp.study.stats",
    "write_comparison": "utpp.study.compare",
}

__all__ = sorted([*_EXPORTS, "__version__"])

__version__: str  # set by __getattr__ on first use


def _version() -> str:
    """The installed distribution's version (``0.0.0+unknown`` in a source tree without one)."""
    from importlib import metadata  # only now: see the module docstring

    try:
        found: str = metadata.version("utpp")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a source tree
        found = "0.0.0+unknown"
    return found


def load_entry(entry: str) -> Any:
    """The object an entry point ``"module:name"`` names, importing its module now.

    utpp's registries (commands, controllers, map formats, map listings) name what they
    dispatch to this way, so that a module is imported only when it is used: a command
    line's start-up then pays only for what the command runs.

    Parameters
    ----------
    entry : str
        ``"package.module:name"``.

    Returns
    -------
    object
        ``getattr(importlib.import_module("package.module"), "name")``.
    """
    module, _, name = entry.partition(":")
    return getattr(importlib.import_module(module), name)


def lazy_exports(
    package: str,
    exports: Mapping[str, str],
    computed: Mapping[str, Callable[[], Any]] | None = None,
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of a package whose names load on
    first use (PEP 562); a package ends with
    ``__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : Mapping[str, str]
        Public name -> the module that defines it.
    computed : Mapping[str, Callable[[], Any]], optional
        Names whose value a function gives on first use (``__version__``).

    Returns
    -------
    tuple
        ``__getattr__(name)``, which imports ``name`` from its module (or computes it) on
        first use and keeps it as a plain attribute of the package (an unknown name raises
        ``AttributeError``), and ``__dir__()``, the package's attributes with the names not
        yet loaded.
    """
    extra = dict(computed or {})

    def __getattr__(name: str) -> Any:
        if name in extra:
            value = extra[name]()
        elif name in exports:
            value = getattr(importlib.import_module(exports[name]), name)
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        setattr(sys.modules[package], name, value)  # the next lookup is a plain attribute
        return value

    def __dir__() -> list[str]:
        return sorted({*vars(sys.modules[package]), *exports, *extra})

    return __getattr__, __dir__


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, {"__version__": _version})


# --- numba's compile cache -------------------------------------------------------------------

_COMPILED = ("controllers", "envs", "kernels", "roads", "sim", os.path.join("viz", "report"))
"""The subpackages whose modules hold functions compiled with numba's ``cache=True``."""


def _can_write(folder: str) -> bool:
    """Whether ``folder`` is a folder this process can write in, or could be created (its
    nearest existing ancestor is one), as numba's :func:`os.makedirs` of a cache folder."""
    path = os.path.abspath(folder)
    while not os.path.lexists(path):
        parent = os.path.dirname(path)
        if parent == path:
            return False
        path = parent
    return os.path.isdir(path) and os.access(path, os.W_OK | os.X_OK)


def _user_cache() -> str | None:
    """numba's user-wide cache folder (``numba.misc.appdirs.user_cache_dir("numba")``)."""
    if sys.platform == "win32":
        local = os.environ.get("LOCALAPPDATA")
        return os.path.join(local, "numba", "Cache") if local else None
    if sys.platform == "darwin":
        return os.path.expanduser("~/Library/Caches/numba")
    return os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "numba")


def _private_temp_folder() -> str | None:
    """A folder of this user's alone in the system's temporary folder (None if there is none).

    ``utpp-numba-cache-UID``, created with mode 0o700 and reused by later runs, so that the
    kernels compile once; a new folder instead (:func:`tempfile.mkdtemp`) when that name is
    anything but a folder of this user's that no one else may write, for numba unpickles
    what it finds there, or where there are no user ids (Windows).
    """
    import contextlib
    import tempfile  # only here: it imports random and shutil

    try:
        uid = os.getuid() if hasattr(os, "getuid") else None
        if uid is not None:
            path = os.path.join(tempfile.gettempdir(), f"utpp-numba-cache-{uid}")
            with contextlib.suppress(FileExistsError):  # made by an earlier run, or not: see below
                os.mkdir(path, 0o700)
            found = os.lstat(path)
            if stat.S_ISDIR(found.st_mode) and found.st_uid == uid and not found.st_mode & 0o077:
                return path
        return tempfile.mkdtemp(prefix="utpp-numba-cache-")
    except OSError:
        return None


def _numba_cache_fallback() -> None:
    """Point ``NUMBA_CACHE_DIR`` at a private temporary folder when numba has nowhere to cache.

    The kernels are compiled with ``cache=True``: numba caches each function in the folder
    ``NUMBA_CACHE_DIR`` names if it can write there, else in a ``__pycache__`` beside its
    source, else in the user's cache folder (``~/.cache/numba``, ``$XDG_CACHE_HOME/numba``);
    a read-only installation falls back to the user's folder by itself. Where none of them
    can be written (a read-only installation and a read-only or missing home), numba refuses
    to define a cached function, and importing the kernels fails. Then, and only then, the
    variable is set to :func:`_private_temp_folder` (replacing an unwritable one); as this
    runs before the package imports numba, numba reads it (a numba imported earlier is told
    to read its configuration again).
    """
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given and _can_write(given):
        return
    here = os.path.dirname(os.path.abspath(__file__))
    if all(_can_write(os.path.join(here, sub, "__pycache__")) for sub in _COMPILED):
        return
    user = _user_cache()
    if user is not None and _can_write(user):
        return
    folder = _private_temp_folder()
    if folder is None:
        return
    os.environ["NUMBA_CACHE_DIR"] = folder
    config = sys.modules.get("numba.core.config")
    if config is not None:
        config.reload_config()


_numba_cache_fallback()
