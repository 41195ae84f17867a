"""utpp: unscented-transform pure pursuit path tracking under uncertainty.

This module is the public API: every name of ``__all__`` is importable from ``utpp``; see the
README for a short example. The names load lazily (PEP 562): ``import utpp`` imports neither
numba nor matplotlib, and ``utpp.simulate`` imports the simulator on first use. Each name
lives in the module given by the table below, where its documentation is. ``__version__``,
the installed package's version, is read from its metadata on first use too
(:mod:`importlib.metadata` takes about a third of NumPy's import time to load).
"""

from __future__ import annotations

import importlib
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


def __getattr__(name: str) -> Any:
    """Import the public ``name`` from its module on first use (PEP 562)."""
    if name == "__version__":
        value: Any = _version()
    else:
        module = _EXPORTS.get(name)
        if module is None:
            raise AttributeError(f"module 'utpp' has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next lookup is a plain attribute
    return value


def __dir__() -> list[str]:
    """The module's attributes, the public names not yet loaded included."""
    return sorted({*globals(), *_EXPORTS, "__version__"})
