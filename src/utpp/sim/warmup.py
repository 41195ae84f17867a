"""Compiling ahead of the first run: ``utpp warmup``.

numba compiles the closed loop of a *case* (the road's kind, the steering law, the noise
model, with or without the UKF, the vehicle model; :func:`utpp.kernels.loop.case_block`) the
first time the case runs, and caches it on disk, so only a case's first run pays for it.
:func:`warmup` runs each case once, one run of two steps, so that later runs load it from the
cache: by default the cases of the bundled examples and of ``utpp reproduce``; with
``every=True`` every combination of road kind, law, noise and vehicle model.
"""

from __future__ import annotations

import contextlib
import itertools
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from utpp.controllers.registry import controller_types
from utpp.errors import UtppWarning
from utpp.sim import progress
from utpp.sim.config import ExperimentConfig, apply_overrides, load_config
from utpp.sim.examples import EXAMPLES, examples
from utpp.sim.experiment import build_experiment
from utpp.sim.maneuver import run_maneuver
from utpp.sim.progress import Progress
from utpp.sim.scenarios import PAPER_CASES, PAPER_ROADS, paper_config
from utpp.sim.simulate import simulate

__all__ = ["WarmCase", "every_case", "usual_cases", "warmup"]

_SHORT = {"simulation.runs": 1, "simulation.steps": 2}

NOISES: dict[str, dict[str, object]] = {
    "no noise": {"noise.enabled": False},
    "paper noise": {"noise.enabled": True, "noise.model": "paper"},
    "measurement": {"noise.enabled": True, "noise.model": "measurement"},
    "measurement + UKF": {
        "noise.enabled": True,
        "noise.model": "measurement",
        "estimator.type": "ukf",
    },
}
"""The noise models of :func:`every_case`, as experiment-file overrides."""


@dataclass(frozen=True)
class WarmCase:
    """One case to compile: a name and the experiment that runs it."""

    name: str
    config: ExperimentConfig


def usual_cases() -> list[WarmCase]:
    """The cases a new user runs first: every bundled example (the parking manoeuvre runs
    the closed loop of its segments' case) and the paper's roads in its three cases."""
    out = [
        WarmCase(f"example {ex.name}", load_config(EXAMPLES / f"{ex.name}.toml"))
        for ex in examples()
    ]
    out += [
        WarmCase(f"paper {road}, {case}", paper_config(road, case))
        for road in PAPER_ROADS
        for case in PAPER_CASES
    ]
    return out


def _laws() -> Iterator[tuple[str, dict[str, object]]]:
    for name in controller_types():
        if name == "python":  # a user's controller needs its entry; mpc runs the same
            continue  # paused loop
        yield name, {"controller.type": name}
        if name == "utpp":
            yield "utpp second order", {"controller.type": name, "ut.method": "second_order"}


def every_case() -> list[WarmCase]:
    """Every combination of the road kinds (the paper's straight road and circle, the
    curved OpenDRIVE lane of ``curves_utpp``), the registered controllers (UTPP also in its
    second-order limit; not ``python``, which needs a user's entry: ``mpc`` runs the same
    paused loop), :data:`NOISES` and the vehicle models ``paper`` and ``exact``."""
    roads = {
        "line": paper_config("straight", "utpp_with_noise"),
        "circle": paper_config("circle", "utpp_with_noise"),
        "curve": load_config(EXAMPLES / "curves_utpp.toml"),
    }
    out = []
    for (road, base), (law, law_keys), (noise, noise_keys), model in itertools.product(
        roads.items(), _laws(), NOISES.items(), ("paper", "exact")
    ):
        keys = {**law_keys, **noise_keys, "vehicle.model": model}
        out.append(WarmCase(f"{road}, {law}, {noise}, {model}", apply_overrides(base, keys)))
    return out


@contextlib.contextmanager
def _no_compile_notice() -> Iterator[None]:
    saved = progress.COMPILE_NOTICE
    progress.COMPILE_NOTICE = False
    try:
        yield
    finally:
        progress.COMPILE_NOTICE = saved


def warmup(
    *, every: bool = False, log: Callable[[str], None] | None = None
) -> list[tuple[str, float]]:
    """Run each case of :func:`usual_cases` (or, with ``every``, :func:`every_case`) once,
    so that numba compiles and caches its closed loop; returns each case's name and wall
    time [s] (about the compile time on an empty cache, a few milliseconds on a warm one).
    ``log`` receives one line per case."""
    cases = every_case() if every else usual_cases()
    done = []
    # the lines say what is compiled; the maps' own warnings are for their users' runs
    with (
        Progress("warmup", len(cases), "cases") as bar,
        warnings.catch_warnings(),
        _no_compile_notice(),
    ):
        warnings.simplefilter("ignore", UtppWarning)
        for case in cases:
            began = time.perf_counter()
            config = apply_overrides(case.config, _SHORT)
            if config.road["type"] == "maneuver":  # cusps: segment by segment
                run_maneuver(config)
            else:
                simulate(**build_experiment(config).simulate_kwargs(), trajectories=False)
            seconds = time.perf_counter() - began
            done.append((case.name, seconds))
            if log is not None:
                log(f"{case.name}: {seconds:.1f} s")
            bar.add()
    return done
