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
from utpp.sim.config import build_experiment, parse_config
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
