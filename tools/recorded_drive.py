"""Write the bundled recorded drive ``src/utpp/data/examples/recorded_drive.bag``.

Run with ``python tools/recorded_drive.py [--out PATH]``. The drive is run 0 of the
paper's straight-road experiment (``recorded_drive.toml``, the setting of
``paper_straight_utpp.toml``: UTPP, the paper's noise model, eq. 46, with
sigma = (0, 0.1 m, 10 deg)) simulated by :func:`utpp.sim.simulate`, written with rosbags as a
ROS 1 bag:

- ``/amcl_pose`` ``geometry_msgs/PoseWithCovarianceStamped``, frame ``map``: the pose of each
  period (what the controller steered from) with the true covariance of the noise,
  ``diag(0, 0.1^2, (10 deg)^2)`` in the x, y, yaw block of its 6x6 matrix;
- ``/plan`` ``nav_msgs/Path``: the road ``y = 0`` from x = -5 m to x = 60 m, once;
- ``/cmd`` ``ackermann_msgs/AckermannDriveStamped``: the steering the simulation applied,
  after each pose.

Stamps: 1,700,000,000 s plus the simulation time. ``utpp replay`` of this bag with
``--controllers utpp`` gives back the recorded command (tests/test_replay.py).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from utpp.sim.bag import drive_messages, ros_typestore, write_bag
from utpp.sim.config import apply_overrides, load_config
from utpp.sim.examples import EXAMPLES
from utpp.sim.experiment import build_experiment
from utpp.sim.simulate import simulate

T0 = 1_700_000_000_000_000_000
"""The first stamp [ns]."""


def drive(experiment_file: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Stamps [ns], poses (n, 3), covariances (n, 3, 3) and steering [rad] of run 0."""
    config = apply_overrides(load_config(experiment_file), {"simulation.runs": 1})
    e = build_experiment(config)
    result = simulate(**e.simulate_kwargs())
    n = int(result.row_counts[0])
    poses = result.poses[0, :n]
    steer = result.steer[0, :n]
    stamps = T0 + np.round(np.arange(n) * e.dt * 1e9).astype(np.int64)
    cov = np.broadcast_to(e.covariance.matrix, (n, 3, 3))
    return stamps, poses, cov, steer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=EXAMPLES / "recorded_drive.bag")
    args = parser.parse_args()
    stamps, poses, cov, steer = drive(EXAMPLES / "recorded_drive.toml")
    if args.out.exists():
        args.out.unlink()
    store = ros_typestore(ros1=True)
    path = np.array([[-5.0, 0.0], [60.0, 0.0]])
    write_bag(
        args.out, "ros1", drive_messages(store, stamps, poses, cov, path=path, commands=steer)
    )
    print(f"wrote {args.out}: {len(stamps)} poses, {args.out.stat().st_size:,} bytes")


if __name__ == "__main__":
    main()
