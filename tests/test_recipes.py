"""The recipe "Add a controller" of docs/architecture.md, followed at test time.

A pure pursuit with a fixed look-ahead distance is declared and registered here, as a new
module of ``utpp.controllers`` would do it, then selected by ``[controller] type`` in an
experiment file and by ``utpp compare --controllers``. Its law is the kernels' PP law with
``K_d = 0`` and ``d_min = d``, so it must steer as the closed form on a straight road and as
:class:`PurePursuit` with those parameters, bit for bit, in every entry point.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from numpy.typing import ArrayLike, NDArray

from utpp.cli import main
from utpp.controllers import PHYSICAL_STEER_LIMIT, PurePursuit, Steering, registry
from utpp.controllers.compiled import controller_vector
from utpp.controllers.pure_pursuit import compiled_steer
from utpp.errors import ConfigError
from utpp.kernels import codes
from utpp.roads import Circle, Line
from utpp.roads.base import Road
from utpp.roads.keys import Key, positive
from utpp.sim.config import parse_config
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate
from utpp.sim.tracker import Tracker
from utpp.study.compare import parse_specs


@dataclass(frozen=True)
class FixedLookaheadPursuit:
    """Pure pursuit toward the road point at a fixed distance ``d`` [m] (no speed term).

    Parameters
    ----------
    wheelbase : float
        ``L_V`` [m], > 0.
    distance : float
        ``d`` [m], > 0.
    max_steer : float or None
        Steering limit [rad]; None: only the physical bound.
    """

    type: ClassVar[str] = "fixed-pp"
    keys: ClassVar[Mapping[str, Mapping[str, Key]]] = {
        "controller": {"distance": Key(float, 2.0, positive)}
    }

    wheelbase: float = 1.0
    distance: float = 2.0
    max_steer: float | None = None

    def __post_init__(self) -> None:
        for name in ("wheelbase", "distance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"FixedLookaheadPursuit.{name} must be > 0, got {value!r}")

    @classmethod
    def from_experiment(cls, settings: registry.ExperimentSettings) -> FixedLookaheadPursuit:
        return cls(settings.vehicle["wheelbase"], settings.controller["distance"],
                   settings.steer_limit)  # fmt: skip

    @property
    def steer_limit(self) -> float:
        return PHYSICAL_STEER_LIMIT if self.max_steer is None else self.max_steer

    def lookahead_distance(self, speed: float) -> float:
        return self.distance

    def pack(self, ctrl: NDArray[np.float64]) -> None:
        ctrl[codes.C_TYPE] = float(codes.ControlLaw.PP)
        ctrl[codes.C_WHEELBASE] = self.wheelbase
        ctrl[codes.C_GAIN] = 0.0
        ctrl[codes.C_DMIN] = self.distance
        ctrl[codes.C_DMAX] = math.inf
        ctrl[codes.C_LIMIT] = self.steer_limit

    def steer(
        self,
        road: Road,
        poses: ArrayLike,
        speed: float,
        station: ArrayLike | None = None,
        factor: ArrayLike | None = None,
    ) -> Steering:
        return compiled_steer(self, road, poses, speed, station, factor)


@pytest.fixture
def fixed_pp() -> Iterator[type]:
    registry.register(FixedLookaheadPursuit)
    yield FixedLookaheadPursuit
    registry.unregister("fixed-pp")


EXPERIMENT = """
[road]
type = "circle"
[vehicle]
wheelbase = 1.5
speed = 2.0
[controller]
type = "{kind}"
{extra}
[simulation]
steps = 80
runs = 4
seed = 7
"""
PP_EQUIVALENT = "lookahead_gain = 0.0\nmin_lookahead = 2.5"


def _experiment(kind: str, extra: str):
    import tomllib

    return parse_config(tomllib.loads(EXPERIMENT.format(kind=kind, extra=extra)))


def test_steering_is_the_closed_form_on_a_straight_road(fixed_pp) -> None:
    """On the road y = 0 a pose (x, e, 0) with |e| < d aims at y_e = -e: delta =
    atan(-2 L e / d^2); beyond d it falls back to the foot point: atan(-2 L / e)."""
    controller = fixed_pp(wheelbase=1.5, distance=2.5)
    e = np.array([-2.0, -0.7, 0.0, 0.3, 1.9, 3.0, -4.0])
    poses = np.stack((np.linspace(-5.0, 5.0, e.size), e, np.zeros_like(e)), axis=-1)
    got = controller.steer(Line(0.0, 0.0, 0.0), poses, speed=7.0)
    inside = np.abs(e) < 2.5
    far = np.where(inside, 1.0, e)  # the fallback's |q| = |e| (1: unused)
    expected = np.where(inside, np.arctan(-2 * 1.5 * e / 2.5**2), np.arctan(-2 * 1.5 / far))
    np.testing.assert_allclose(got.angle, expected, rtol=0.0, atol=1e-15)
    np.testing.assert_array_equal(got.fallback, ~inside)


def test_it_steers_as_the_equivalent_pure_pursuit_bit_for_bit(fixed_pp) -> None:
    controller = fixed_pp(wheelbase=1.5, distance=2.5)
    pursuit = PurePursuit(wheelbase=1.5, lookahead_gain=0.0, min_lookahead=2.5)
    rng = np.random.default_rng(3)
    poses = np.column_stack(
        (rng.uniform(-6, 6, 500), rng.uniform(-1, 11, 500), rng.uniform(-np.pi, np.pi, 500))
    )
    road = Circle(0.0, 5.0, 5.0)
    a, b = controller.steer(road, poses, 3.0), pursuit.steer(road, poses, 3.0)
    assert np.array_equal(a.angle, b.angle) and np.array_equal(a.fallback, b.fallback)
    # both directions, and both the look-ahead circle and its fallback: a test that can fail
    assert (a.angle > 0).any() and (a.angle < 0).any() and 0 < a.fallback.sum() < a.fallback.size
    ctrl, factor = controller_vector(controller)
    assert ctrl[codes.C_TYPE] == codes.ControlLaw.PP and ctrl[codes.C_DMIN] == 2.5
    assert np.array_equal(factor, np.zeros((3, 3)))
    tracker_a, tracker_b = Tracker(road, controller, speed=3.0), Tracker(road, pursuit, speed=3.0)
    for pose in poses[:20]:
        assert tracker_a.steer(pose) == tracker_b.steer(pose)


def test_selected_by_the_experiment_file_and_simulated_as_pp(fixed_pp) -> None:
    config = _experiment("fixed-pp", "distance = 2.5")
    experiment = build_experiment(config)
    assert experiment.controller == fixed_pp(wheelbase=1.5, distance=2.5)
    reference = build_experiment(_experiment("pp", PP_EQUIVALENT))
    a = simulate(**experiment.simulate_kwargs())
    b = simulate(**reference.simulate_kwargs())
    assert np.array_equal(a.poses, b.poses) and np.array_equal(a.steer, b.steer)
    assert np.array_equal(a.fallback, b.fallback)
    assert np.ptp(a.poses[:, -1, 1]) > 0.0  # the runs' noise differs: four different paths
    with pytest.raises(ConfigError, match=r"\[controller\] distance = -1.0: must be > 0"):
        _experiment("fixed-pp", "distance = -1.0")


def test_selected_by_compare_specs_and_the_cli(fixed_pp, tmp_path: Path) -> None:
    config = _experiment("pp", PP_EQUIVALENT + "\ndistance = 2.5")
    specs = parse_specs(config, "pp,fixed-pp,fixed-pp:controller.distance=1.0", runs=3)
    assert [s.kind for s in specs] == ["pp", "fixed-pp", "fixed-pp"]
    assert specs[2].config.controller["distance"] == 1.0
    path = tmp_path / "fixed.toml"
    path.write_text(EXPERIMENT.format(kind="pp", extra=PP_EQUIVALENT + "\ndistance = 2.5"))
    out = tmp_path / "cmp"
    argv = ["compare", str(path), "--controllers", "pp,fixed-pp", "--runs", "4"]
    assert main([*argv, "--out", str(out)]) == 0
    with (out / "metrics.csv").open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    by_kind = {kind: [r for r in rows if r["controller"] == kind] for kind in ("pp", "fixed-pp")}
    assert len(by_kind["pp"]) == len(by_kind["fixed-pp"]) == 4
    for pp_row, fixed_row in zip(by_kind["pp"], by_kind["fixed-pp"], strict=True):
        assert {k: v for k, v in pp_row.items() if k != "controller"} == {
            k: v for k, v in fixed_row.items() if k != "controller"
        }
    assert float(by_kind["pp"][0]["rms_lateral"]) > 0.0


def test_unregistered_types_and_controllers_are_refused(fixed_pp) -> None:
    registry.unregister("fixed-pp")
    try:
        with pytest.raises(ConfigError, match=r"unknown controller type 'fixed-pp' \(allowed: pp,"):
            parse_specs(_experiment("pp", ""), "pp,fixed-pp", runs=2)
        with pytest.raises(ConfigError, match=r"\[controller\] type = 'fixed-pp': must be one of"):
            _experiment("fixed-pp", "")
        with pytest.raises(ConfigError, match="FixedLookaheadPursuit declares all of type, keys"):
            controller_vector(FixedLookaheadPursuit())
    finally:
        registry.register(FixedLookaheadPursuit)

    class SteersOnly:
        def steer(self, road, poses, speed, station=None, factor=None): ...

    with pytest.raises(ConfigError, match=r"SteersOnly has a steer method.*lacks type, keys, "):
        controller_vector(SteersOnly())
    with pytest.raises(ConfigError, match="not a utpp controller: "):
        controller_vector(object())


def test_registration_checks_what_a_class_declares(fixed_pp) -> None:
    with pytest.raises(ConfigError, match="without from_experiment, pack"):
        registry.register(type("Half", (), {"type": "half", "keys": {}}))

    def declare(name: str, keys: Mapping[str, Mapping[str, Key]]) -> type:
        members = {"type": name, "keys": keys, "from_experiment": None, "pack": None}
        return type("Other", (), members)

    with pytest.raises(ConfigError, match="'pp': already the type of PurePursuit"):
        registry.register(declare("pp", {}))
    with pytest.raises(ConfigError, match=r"keys\['vehicle'\]: unknown section"):
        registry.register(declare("other", {"vehicle": {}}))
    with pytest.raises(ConfigError, match=r"\['distance'\]: declared differently by Fixed"):
        registry.register(declare("other", {"controller": {"distance": Key(float, 3.0)}}))
    with pytest.raises(ConfigError, match=r"\['lookahead_point'\]: reserved"):
        registry.register(declare("other", {"controller": {"lookahead_point": Key(str, "x")}}))
    with pytest.raises(ConfigError, match="type = 'a:b': must be a non-empty string"):
        registry.register(declare("a:b", {}))
    assert "other" not in registry.controller_types()


# --- "Add a vehicle model" -------------------------------------------------------------------
# A model is a code of the compiled loop, so the recipe edits source files: the test follows it
# on a copy of the package (the enum member, the kernel and its dispatch line, the Literal of
# Vehicle.model) and runs the copy in a subprocess.

_MIDPOINT_KERNEL = '''

@njit(**KERNEL)
def midpoint_update(
    x: float, y: float, yaw: float, steer: float, speed: float, wheelbase: float, dt: float
) -> tuple[float, float, float]:
    """A second-order pose update: the move of v T along the heading at mid-period."""
    move = speed * dt
    beta = move * math.tan(steer) / wheelbase
    mid = yaw + 0.5 * beta
    return x + move * math.cos(mid), y + move * math.sin(mid), yaw + beta
'''

_RUN_COPY = """
import sys
import numpy as np
from utpp.sim.config import parse_config
from utpp.study.experiments import run_config

config = parse_config({
    "road": {"type": "line", "slope": 0.0, "intercept": 0.0},
    "vehicle": {"wheelbase": 1.0, "speed": 2.0, "model": "midpoint"},
    "controller": {"type": "pp", "lookahead_gain": 1.0},
    "noise": {"enabled": False},
    "simulation": {"dt": 0.1, "steps": 60, "runs": 1, "start_y": 0.8, "start_yaw_deg": 20.0},
})
result = run_config(config)
np.savez(sys.argv[1], poses=result.poses[0], steer=result.steer[0])
"""


def _add_midpoint_model(package: Path) -> None:
    """The recipe's three edits, on a copy of the package."""
    codes = package / "kernels" / "codes.py"
    text = codes.read_text()
    anchor = '    STD = 4\n    """'
    assert anchor in text
    end = text.index('"""', text.index(anchor) + len(anchor)) + 3
    codes.write_text(
        text[:end] + '\n    MIDPOINT = 5\n    """The mid-period heading."""' + text[end:]
    )

    vehicle = package / "kernels" / "vehicle.py"
    text = vehicle.read_text()
    dispatch = "    if model == VehicleModel.EXACT:\n"
    assert dispatch in text
    text = text.replace(
        dispatch,
        "    if model == VehicleModel.MIDPOINT:\n"
        "        return midpoint_update(x, y, yaw, steer, speed, wheelbase, dt)\n" + dispatch,
    )
    at = text.index("@njit(**KERNEL)\ndef step(")
    vehicle.write_text(text[:at] + _MIDPOINT_KERNEL.lstrip("\n") + "\n\n" + text[at:])

    kinematic = package / "vehicles" / "kinematic.py"
    text = kinematic.read_text()
    entry = 'Literal["paper", "exact", "ks", "st", "std"]'
    assert entry in text  # _MODELS reads the enum
    kinematic.write_text(text.replace(entry, entry[:-1] + ', "midpoint"]'))


def test_add_a_vehicle_model_by_the_recipe(tmp_path):
    import shutil
    import subprocess
    import sys

    import utpp

    package = tmp_path / "src" / "utpp"
    shutil.copytree(
        Path(utpp.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__")
    )
    _add_midpoint_model(package)
    out = tmp_path / "run.npz"
    env = {**os.environ, "PYTHONPATH": str(package.parent), "NUMBA_CACHE_DIR": str(tmp_path / "nb")}
    done = subprocess.run(
        [sys.executable, "-c", _RUN_COPY, str(out)], env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    run = np.load(out)
    poses, steer = run["poses"], run["steer"]
    # the loop moved every pose by the new model: the mid-period heading, replayed in NumPy
    move, beta = 2.0 * 0.1, 2.0 * 0.1 * np.tan(steer[:-1]) / 1.0
    mid = poses[:-1, 2] + 0.5 * beta
    want = np.column_stack(
        (
            poses[:-1, 0] + move * np.cos(mid),
            poses[:-1, 1] + move * np.sin(mid),
            poses[:-1, 2] + beta,
        )
    )
    np.testing.assert_allclose(poses[1:], want, rtol=0.0, atol=1e-12)
    # ... and not by the paper's update (the final heading), which differs at this steering
    paper = poses[:-1, 0] + move * np.cos(poses[:-1, 2] + beta)
    assert np.max(np.abs(paper - poses[1:, 0])) > 1e-4
    # the copy's experiment schema takes the new name; the original package does not
    from utpp.sim.config import VEHICLE_MODELS

    assert "midpoint" not in VEHICLE_MODELS
