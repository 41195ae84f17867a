"""A Gymnasium environment for path tracking under pose uncertainty: ``utpp/PathTracking-v0``.

``import utpp.envs`` registers the environment (Gymnasium >= 1.0, the optional extra
``utpp[gym]``)::

    import gymnasium
    import utpp.envs  # noqa: F401

    env = gymnasium.make("utpp/PathTracking-v0", config="examples/curves_utpp.toml")
    envs = gymnasium.make_vec("utpp/PathTracking-v0", num_envs=1024,
                              vectorization_mode="vector_entry_point")

Any experiment file works (every road type, vehicle model, noise model, estimator and
actuator limit). Each environment is one run of :func:`utpp.sim.simulate`'s closed loop, stepped
by the same compiled functions (:mod:`utpp.kernels.loop`).

Observation (``Box``, float64): what the controller sees, not the truth -- the observed
pose's lateral offset [m] and heading error [rad] from the road at its station, the speed
[m/s], the standard deviations of x, y [m] and yaw [rad] (the configured covariance, or the
UKF's), and the road curvature [1/m] at ``curvature_ahead`` metres ahead of the observed
pose's station (:func:`observation_names`). With the paper's noise model the controller sees
the (redrawn) pose itself.

Action (``Box`` ``(1,)``, [rad], bounded by the steering limit): the steering command, or
with ``action="residual"`` a correction added to the configured controller's command. An
action outside the space is refused (a ValueError; clip first, ``gymnasium.wrappers.ClipAction``).
The steering bound, the experiment's actuator limits (angle, rate) and regulated speed apply
after it.

Reward: ``-(e^2 + w_rate * ((delta_k - delta_{k-1}) / dt)^2)`` with ``e`` the true lateral
offset [m] after the step and ``delta`` the applied steering (``delta_{-1} = 0``).
``terminated`` when ``|e| > lane_half_width`` or the vehicle reaches the end of an open road;
``truncated`` after ``[simulation] steps`` steps.

``info``: ``pose`` (true rear-axle pose), ``lateral_true``, ``station``, ``reference_steer``
(the configured controller's command for the returned observation), ``steer`` (applied),
``command`` (the command given to the actuator), ``fallback``, ``step``, ``seed``, ``run``.

Seeding: ``reset(seed=s)`` plays run 0 of ``utpp simulate`` with ``seed = s``; later resets
without a seed play runs 1, 2, ... Stepped with ``info["reference_steer"]``, an episode is
that run's trajectory.
"""

from __future__ import annotations

from utpp.envs.core import ACTIONS, EnvOptions, UkfFailedError
from utpp.envs.path_tracking import PathTrackingEnv, PathTrackingVectorEnv, observation_names

__all__ = [
    "ACTIONS",
    "ENV_ID",
    "EnvOptions",
    "PathTrackingEnv",
    "PathTrackingVectorEnv",
    "UkfFailedError",
    "observation_names",
]

ENV_ID = "utpp/PathTracking-v0"


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="utpp.envs.path_tracking:PathTrackingEnv",
            vector_entry_point="utpp.envs.path_tracking:PathTrackingVectorEnv",
            disable_env_checker=False,
        )


_register()
