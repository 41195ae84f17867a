"""Pure pursuit with a curvature feed-forward, as a user's controller of utpp.

The protocol (utpp.controllers.python): ``__init__(config)`` gets the [controller] table,
``reset(runs, road, config)`` the road and the whole experiment, ``steer(obs)`` returns one
steering angle [rad] per run. Pure pursuit's arc curvature ``2 y / d^2`` toward the
look-ahead point, plus ``feedforward_gain`` times the road's curvature at the nearest point.
"""

import numpy as np


class PurePursuitFeedForward:
    def __init__(self, config):
        self.gain = float(config["lookahead_gain"])  # K_d [s], the key pp reads
        self.feedforward = float(config.get("feedforward_gain", 0.2))  # a key of its own [-]

    def reset(self, runs, road, config):
        self.road = road
        self.wheelbase = float(config["vehicle"]["wheelbase"])

    def steer(self, obs):
        d = self.gain * obs.speed  # look-ahead distance [m]
        target = self.road.lookahead(obs.pose, d, obs.station)
        x, y = target.point[:, 0], target.point[:, 1]
        r2 = np.where(target.fallback, x * x + y * y, d * d)
        kappa = self.road.curvature_at(obs.station)
        return np.arctan(self.wheelbase * (2.0 * y / r2 + self.feedforward * kappa))
