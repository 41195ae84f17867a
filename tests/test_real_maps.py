"""Real maps driven to their ends: no steering spike at a road end, no spin at a lane kink.

The bars of the issue "Real maps, correctly": on curves.xodr lane -1 the largest |steering|
in the last 5 m of noisy PP and UTPP runs is at most 1.5 times the 99th percentile over the
rest of the runs; UTPP with the paper's noise on two_plus_one.xodr lane -1 never turns the
vehicle by more than 0.6 rad in one step.
"""

from pathlib import Path

import numpy as np
import pytest

from utpp.roads.curve import CurveRoad
from utpp.sim.config import apply_overrides, load_config
from utpp.sim.examples import EXAMPLES, MAPS
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
CURVES = EXAMPLES / "curves_utpp.toml"


def _runs(overrides):
    config = apply_overrides(load_config(CURVES), overrides)
    experiment = build_experiment(config)
    return experiment.road, simulate(**experiment.simulate_kwargs())


@pytest.mark.parametrize("controller", ["pp", "utpp"])
def test_no_steering_spike_at_the_road_end(controller):
    road, _ = _runs({})
    assert isinstance(road, CurveRoad)
    overrides = {
        "controller.type": controller,
        "road.s_start": road.length - 170.0,
        "simulation.runs": 12,
        "simulation.steps": 600,
    }
    road, result = _runs(overrides)
    assert np.all(result.rows < 600)  # every run reached the end of the road
    near_end = result.station > road.length - 5.0
    rest = np.abs(result.steer[np.isfinite(result.steer) & ~near_end])
    last = np.abs(result.steer[near_end])
    assert last.size >= 12
    assert last.max() <= 1.5 * np.percentile(rest, 99)


def test_utpp_does_not_spin_at_the_lane_links_of_two_plus_one():
    overrides = {
        "road.file": str(MAPS / "opendrive" / "esmini" / "two_plus_one.xodr"),
        "simulation.runs": 20,
        "simulation.steps": 1200,
    }
    road, result = _runs(overrides)
    assert road.length > 400.0
    # the turn of the vehicle model in one step, beta = v T tan(delta) / L_V (the redraw's
    # yaw noise, sigma 10 deg per step, comes on top and is not the controller's doing)
    turn = 5.0 * 0.1 * np.abs(np.tan(result.steer)) / 2.7
    assert np.nanmax(turn) <= 0.6
    assert np.all(result.rows < 1200)  # the runs drove the whole lane
