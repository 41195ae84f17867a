"""The reference of every speed ratio: UTPP on the paper's circle in plain scalar Python.

A literal transcription, using only :mod:`math`, :mod:`random` and plain floats, of one
closed-loop run-step of the paper's circle experiment: road circle centre (0, 5), R = 5 m,
counter-clockwise; start (0, 0.5, 0); L_V = 1 m, v = 1 m/s, K_d = 1 s, T = 0.1 s;
sigma = (0, 0.1 m, 10 deg), alpha = 1e-3, kappa = 0. Each run-step

1. accumulates the run's metrics of the pose (lateral offset, heading error, steering),
2. takes the 7 sigma points X_0, X_0 +- sqrt(L + lambda) S_j (S_j: the columns of the
   covariance factor, eq. 4-5),
3. finds each one's look-ahead point in closed form (the intersection of the look-ahead
   circle with the road ahead in the travel direction; where the circles do not meet, the
   road point on the line through the centre whose distance is closest to d_l),
4. steers delta_i = atan(2 L_V y_i / d_l^2) and averages them as
   delta_0 + W_i sum(delta_i - delta_0) (W_0 = 1 - 3 / (L + lambda), W_i = 1 / (2 (L + lambda))),
5. moves the pose by the paper's update (beta = v T tan(delta) / L_V,
   x += v T cos(psi + beta), y += v T sin(psi + beta), psi += beta),
6. redraws it as pose + S z, z from :func:`random.gauss`, and bounds the lateral offset the
   noise may produce to max(0.5 m, |e'|) (moved radially to the edge of that band).

:func:`steps_per_second` times this loop (runs of 300 steps, restarted at the start pose)
for about ``seconds`` of wall time: the reference every ratio of ``bench/throughput.py`` is
taken against. Run as a script (``python bench/reference.py``), it also checks that the
transcription's steering at the start pose agrees with ``utpp.UnscentedPurePursuit.steer``
to 1e-9 rad, and compares its closed-loop metrics over 400 runs with ``utpp.sim.simulate``'s
(the same distribution, different random numbers: they agree within a few standard errors).
"""

from __future__ import annotations

import math
import random
import time

from utpp.sim.examples import EXAMPLES

XC, YC, R, SENSE = 0.0, 5.0, 5.0, 1.0  # road circle, counter-clockwise
START = (0.0, 0.5, 0.0)
WHEELBASE, SPEED, GAIN, DT = 1.0, 1.0, 1.0, 0.1
SIGMA = (0.0, 0.1, math.radians(10.0))
ALPHA, KAPPA, DIM = 1e-3, 0.0, 3
LATERAL_LIMIT = 0.5
STEPS_PER_RUN = 300

SCALE = ALPHA * ALPHA * (DIM + KAPPA)  # L + lambda, without forming lambda
W0 = 1.0 - DIM / SCALE
WI = 1.0 / (2.0 * SCALE)
ROOT = math.sqrt(SCALE)
FACTOR = [[SIGMA[0], 0.0, 0.0], [0.0, SIGMA[1], 0.0], [0.0, 0.0, SIGMA[2]]]  # Sigma = S S^T
TOLERANCE = 1e-9


def pursuit_angle(x: float, y: float, yaw: float, d: float) -> float:
    """Pure-pursuit steering [rad] of one pose on the circle (eq. 40-42, 45, 23)."""
    c_yaw, s_yaw = math.cos(yaw), math.sin(yaw)
    dx, dy = XC - x, YC - y
    cx = c_yaw * dx + s_yaw * dy  # the centre in the vehicle frame
    cy = -s_yaw * dx + c_yaw * dy
    c = math.hypot(cx, cy)
    ex, ey = cx / c, cy / c
    a = (c * c + d * d - R * R) / (2.0 * c)  # law of cosines along the centre direction
    h2 = d * d - a * a
    if h2 < 0.0:  # the circles do not meet: the road point nearest in distance to d
        a = c + R if d > c + R else c - R
        tx, ty = a * ex, a * ey
        return math.atan(2.0 * WHEELBASE * ty / (tx * tx + ty * ty))
    h = math.sqrt(h2)
    ty = a * ey - SENSE * h * ex  # the root ahead in the direction of travel
    return math.atan(2.0 * WHEELBASE * ty / (d * d))


def sigma_points(x: float, y: float, yaw: float) -> list[tuple[float, float, float]]:
    """X_0 and X_0 +- sqrt(L + lambda) S_j for the columns S_j of the factor (eq. 4-5)."""
    points = [(x, y, yaw)]
    for j in range(DIM):
        ox, oy, oyaw = ROOT * FACTOR[0][j], ROOT * FACTOR[1][j], ROOT * FACTOR[2][j]
        points.append((x + ox, y + oy, yaw + oyaw))
        points.append((x - ox, y - oy, yaw - oyaw))
    return points


def utpp_steer(x: float, y: float, yaw: float) -> float:
    """UTPP steering [rad]: the unscented-transform mean over the 7 sigma points (eq. 39)."""
    d = GAIN * SPEED
    deltas = [pursuit_angle(px, py, pyaw, d) for px, py, pyaw in sigma_points(x, y, yaw)]
    d0 = deltas[0]
    return d0 + WI * sum(di - d0 for di in deltas[1:])


def lateral(x: float, y: float) -> float:
    """Signed lateral offset [m], left of the direction of travel positive."""
    return SENSE * (R - math.hypot(x - XC, y - YC))


def heading_error(x: float, y: float, yaw: float) -> float:
    """Yaw minus the road heading at the nearest road point, wrapped to [-pi, pi)."""
    road = math.atan2(y - YC, x - XC) + SENSE * (math.pi / 2.0)
    return (yaw - road + math.pi) % (2.0 * math.pi) - math.pi


def run_step(x: float, y: float, yaw: float, gauss=random.gauss) -> tuple[float, ...]:
    """One closed-loop step from a pose: ``(steering, x, y, yaw)`` of the steering applied
    and the next pose (paper update, then the redraw with the lateral bound)."""
    delta = utpp_steer(x, y, yaw)
    step = SPEED * DT
    beta = step * math.tan(delta) / WHEELBASE
    yaw += beta
    x += step * math.cos(yaw)
    y += step * math.sin(yaw)
    bound = max(LATERAL_LIMIT, abs(lateral(x, y)))
    z = (gauss(0.0, 1.0), gauss(0.0, 1.0), gauss(0.0, 1.0))
    nx = x + FACTOR[0][0] * z[0] + FACTOR[0][1] * z[1] + FACTOR[0][2] * z[2]
    ny = y + FACTOR[1][0] * z[0] + FACTOR[1][1] * z[1] + FACTOR[1][2] * z[2]
    nyaw = yaw + FACTOR[2][0] * z[0] + FACTOR[2][1] * z[1] + FACTOR[2][2] * z[2]
    e = lateral(nx, ny)
    if abs(e) > bound:  # move radially to the edge of the band
        rx, ry = nx - XC, ny - YC
        rho = math.hypot(rx, ry)
        target = R - SENSE * math.copysign(bound, e)
        nx, ny = XC + target * rx / rho, YC + target * ry / rho
    return delta, nx, ny, nyaw


def run(steps: int, gauss=random.gauss) -> tuple[float, float, float, float]:
    """One run of ``steps`` steps from the start: its RMS and max |lateral offset| [m],
    mean |heading error| [rad] and RMS steering [rad] (the steering of the last pose is
    not computed, so the sums cover the ``steps`` poses that were steered from)."""
    x, y, yaw = START
    sum_e2 = max_e = sum_h = sum_d2 = 0.0
    for _ in range(steps):
        e = lateral(x, y)
        sum_e2 += e * e
        max_e = max(max_e, abs(e))
        sum_h += abs(heading_error(x, y, yaw))
        delta, x, y, yaw = run_step(x, y, yaw, gauss)
        sum_d2 += delta * delta
    return (math.sqrt(sum_e2 / steps), max_e, sum_h / steps, math.sqrt(sum_d2 / steps))


def steps_per_second(seconds: float = 1.0) -> float:
    """Run-steps per second of this transcription, measured over about ``seconds``."""
    rng = random.Random(0)
    gauss = rng.gauss
    done = 0
    began = time.perf_counter()
    while True:
        run(STEPS_PER_RUN, gauss)
        done += STEPS_PER_RUN
        elapsed = time.perf_counter() - began
        if elapsed >= seconds:
            return done / elapsed


def bracketed_rate(before: float, after: float) -> float:
    """The mean of the reference rates measured before and after a benchmark's table
    (run-steps/s), after printing both: the ratios' denominator."""
    mean = 0.5 * (before + after)
    print(
        f"reference (bench/reference.py, scalar Python UTPP on the paper's circle): "
        f"{before:,.0f} before, {after:,.0f} after, mean {mean:,.0f} run-steps/s"
    )
    return mean


def check_against_utpp() -> tuple[float, float, bool]:
    """Steering at the start pose: (this transcription, utpp, |difference| <= 1e-9 rad)."""
    from utpp import Circle, PoseCovariance, PurePursuit, SigmaPoints, UnscentedPurePursuit

    controller = UnscentedPurePursuit(
        PurePursuit(wheelbase=WHEELBASE, lookahead_gain=GAIN),
        PoseCovariance.from_std(*SIGMA),
        SigmaPoints(alpha=ALPHA, kappa=KAPPA),
    )
    road = Circle(XC, YC, R, "ccw")
    theirs = float(controller.steer(road, START, speed=SPEED).angle)
    mine = utpp_steer(*START)
    return mine, theirs, abs(mine - theirs) <= TOLERANCE


def consistency(runs: int = 400) -> None:
    """Print the mean metrics over ``runs`` runs here and in ``utpp.sim.simulate`` (not a bar)."""
    from utpp.sim.config import load_config
    from utpp.sim.experiment import build_experiment
    from utpp.sim.simulate import simulate

    gauss = random.Random(1).gauss
    mine = [run(STEPS_PER_RUN, gauss) for _ in range(runs)]
    config = load_config(EXAMPLES / "paper_circle_utpp.toml")
    kwargs = build_experiment(config).simulate_kwargs()
    kwargs.update(runs=runs, steps=STEPS_PER_RUN)
    m = simulate(**kwargs, trajectories=False)
    theirs = (m.rms_lateral, m.max_lateral, m.mean_heading_error, m.rms_steer)
    names = ("RMS lateral [m]", "max lateral [m]", "mean |heading error| [rad]", "RMS steer [rad]")
    print(f"closed loop, mean over {runs} runs x {STEPS_PER_RUN} steps (not a bar):")
    for i, name in enumerate(names):
        values = [row[i] for row in mine]
        mean = sum(values) / runs
        se = math.sqrt(sum((v - mean) ** 2 for v in values) / (runs - 1) / runs)
        other, other_se = float(theirs[i].mean()), float(theirs[i].std(ddof=1)) / math.sqrt(runs)
        apart = abs(mean - other) / math.hypot(se, other_se)
        print(
            f"  {name:27s} reference {mean:.4f} +- {se:.4f}, utpp.sim.simulate {other:.4f} +- "
            f"{other_se:.4f} (1 s.e.; {apart:.1f} s.e. of the difference apart)"
        )


def main() -> None:
    mine, theirs, ok = check_against_utpp()
    print("reference: UTPP on the paper's circle, plain scalar Python (math, random)")
    print(
        f"steering at the start pose {START}: reference {mine:.15f} rad, "
        f"utpp {theirs:.15f} rad, |difference| {abs(mine - theirs):.2e} rad "
        f"(<= {TOLERANCE:g}): {'PASS' if ok else 'FAIL'}"
    )
    consistency()
    rate = steps_per_second(1.0)
    print(f"reference run-steps/s (about 1 s): {rate:,.0f}")


if __name__ == "__main__":
    main()
