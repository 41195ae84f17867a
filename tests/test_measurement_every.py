"""The UKF corrected with every m-th measurement only (``[estimator] measurement_every``).

Between corrections the filter only predicts: its mean and covariance at a row that is not a
multiple of ``m`` are :func:`utpp.uncertainty.ukf.ukf_predict` (the NumPy implementation) of the
previous row's, with the steering applied there, and the controller sees that prediction.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from utpp.sim.config import ConfigError, apply_overrides, load_config
from utpp.sim.examples import EXAMPLES
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate
from utpp.uncertainty.ukf import UkfParameters, UkfState, ukf_predict

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = EXAMPLES / "paper_circle_utpp.toml"
UKF = {
    "noise.model": "measurement",
    "estimator.type": "ukf",
    "uncertainty.vehicle.sigma_x": 0.1,
    "simulation.runs": 4,
    "simulation.steps": 40,
}


def _run(**extra: object):
    config = apply_overrides(load_config(CIRCLE), {**UKF, **extra})
    experiment = build_experiment(config)
    return experiment, simulate(**experiment.simulate_kwargs())


def test_every_period_is_the_default_bit_for_bit() -> None:
    _, default = _run()
    _, every_one = _run(**{"estimator.measurement_every": 1})
    np.testing.assert_array_equal(default.poses, every_one.poses)
    np.testing.assert_array_equal(default.estimate_cov, every_one.estimate_cov)


@pytest.mark.parametrize("every", [3, 7])
def test_between_corrections_the_filter_only_predicts(every: int) -> None:
    experiment, result = _run(**{"estimator.measurement_every": every})
    kwargs = experiment.simulate_kwargs()
    params: UkfParameters = kwargs["estimator"]
    vehicle = kwargs["vehicle"]
    speed = result.speed if result.speed is not None else np.full_like(result.steer, vehicle.speed)
    checked = 0
    for k in range(1, result.steer.shape[1]):
        state = UkfState(result.observed[:, k - 1], result.estimate_cov[:, k - 1])
        predicted = [
            ukf_predict(
                UkfState(state.mean[i : i + 1], state.cov[i : i + 1]),
                result.steer[i : i + 1, k - 1],
                float(speed[i, k - 1]),
                vehicle.wheelbase,
                result.dt,
                params,
            )
            for i in range(result.steer.shape[0])
        ]
        mean = np.concatenate([p.mean for p in predicted])
        cov = np.concatenate([p.cov for p in predicted])
        if k % every:  # no correction: exactly the prediction
            np.testing.assert_allclose(result.observed[:, k], mean, rtol=0, atol=1e-12)
            np.testing.assert_allclose(result.estimate_cov[:, k], cov, rtol=1e-10, atol=1e-16)
            checked += 1
        else:  # corrected: the covariance shrinks below the prediction's
            assert np.all(np.trace(result.estimate_cov[:, k], axis1=1, axis2=2)
                          < np.trace(cov, axis1=1, axis2=2))  # fmt: skip
    assert checked > 0


def test_the_covariance_grows_between_corrections() -> None:
    _, result = _run(**{"estimator.measurement_every": 5})
    var_y = result.estimate_cov[0, :, 1, 1]
    for start in range(5, 35, 5):  # rows start+1 .. start+4 only predict
        assert np.all(np.diff(var_y[start : start + 5]) > 0.0)
        assert var_y[start + 5] < var_y[start + 4]  # the correction at start + 5


def test_measurement_every_needs_a_filter() -> None:
    config = apply_overrides(
        load_config(CIRCLE), {"noise.model": "measurement", "estimator.measurement_every": 2}
    )
    with pytest.raises(ConfigError, match=r"\[estimator\] measurement_every = 2.*type = 'ukf'"):
        build_experiment(config)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_measurement_every_is_a_positive_integer(bad: object) -> None:
    with pytest.raises((ConfigError, ValueError), match="measurement_every"):
        build_experiment(
            apply_overrides(load_config(CIRCLE), {**UKF, "estimator.measurement_every": bad})
        )
    with pytest.raises(ValueError, match="measurement_every"):
        UkfParameters(np.eye(3), np.eye(3), measurement_every=bad)  # type: ignore[arg-type]
