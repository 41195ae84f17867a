"""Cost account of one closed-loop run-step: ns per run-step on one core, by phase, beside
the floor of each phase.

Run with ``python bench/cost.py [--runs N] [--steps N] [--repeat N] [--case NAME]``. The cases
are those of ``bench/throughput.py`` (the same experiment files and overrides).

Total and outside
    *total*: ``simulate(**build_experiment(config).simulate_kwargs(), trajectories=False)``
    with ``--runs`` x ``--steps`` (default 2000 x 300) on one thread
    (``numba.set_num_threads(1)``), after a small warm-up call, in four calls of a quarter of
    the runs each (``first_run`` set, so that they are the same runs): the sum of the four
    calls' best wall times over ``--repeat`` rounds / (runs x steps). Shorter calls find the
    quiet spells of a shared machine that one long call would not.

    *outside*: ``utpp simulate FILE --out DIR --trajectories none`` (in-process, one thread,
    warm) on the case's resolved file at ``--runs`` and at an eighth of it; of each call, its
    wall time minus the time spent in the compiled loop (``utpp.kernels.loop.simulate_runs``,
    wrapped by a timer for the call); the difference of the two, per added run-step (best of
    ``--repeat`` each). It is what the command adds per run-step around the compiled loop; its
    fixed costs (reading the map, building the road table, the figure of the first 50 runs)
    cancel in the difference.

    The last column compares one core with the scalar-Python reference of
    ``bench/throughput.py``'s ratios (``bench/reference.py``, timed in windows of 0.1 s, one in
    every round of every case, the best of them all): the run-steps per second of the total,
    and those the sum of the floors would give.

Phases
    A small compiled driver per phase calls the kernels' own functions exactly as
    ``utpp.kernels.loop.periods_of_case`` calls them for the case (the law, noise kind,
    filter and vehicle model are compile-time constants of the drivers, as of a case's
    block), in a loop over the inputs of a real run: ``simulate(..., keep_runs=...)`` is run
    once (8 runs of ``--steps`` steps) and its poses, stations, steering, observed poses and
    covariances are replayed step by step through the kernels (the replay checks that they
    reproduce the recorded next pose, station, steering and filter state, and the drivers'
    outputs are compared with the recording: see the "checks" line of each case). Every
    figure is ns per run-step (a driver's pass covers the recorded runs' calls: 301 decisions
    and rows, 300 moves and redraws of a 300-step run). Every driver (and every floor) feeds
    ``0.0 * result`` of one evaluation into the input of the next (the random numbers: into
    the step counter), an exact no-op that the compiler must keep: so each measures the
    latency of its phase, which is what the loop's one chain of dependent periods pays, not
    the throughput of independent calls that the processor overlaps (three independent
    ``fill_row`` a step cost about 1.6 times three times one, unchained). The chain itself
    costs a multiply and an add per evaluation. All items of a case (drivers, floors, the
    total, the command at both sizes) are timed in ``--repeat`` rounds, each item once a
    round (a driver call lasts about 30 ms), and each keeps its best: the machine's other
    jobs come and go, and every item sees the same spells of load.

    * projection: every ``utpp.kernels.road.project`` of the step: the paper redraw's of the
      drawn pose, and of the undrawn pose where the drawn one lies beyond the lateral limit;
      Stanley's of the front axle; the measurement model's of the measured pose, the
      perceived (filtered) pose and the true pose.
    * look-ahead: the target search of the law: ``plain_target`` (PP, each MC-PP sample) or,
      for UTPP, ``local_model`` of the mean pose and the sigma points' ``frame_target`` /
      ``model_target`` as ``utpp_angle`` makes them (the cos and sin of the frames included);
      MC-PP's on the sample poses as ``mcpp_angle`` forms them (forming them is the law's).
    * steering law: the rest of ``steer_law``: a driver of the whole ``steer_law`` (its output
      compared with the recorded steering) minus the look-ahead and the law's projections.
      The sigma points and MC-PP samples, the pursuit angles' ``atan``, the pure heading
      column's turned targets, the UT mean or Monte Carlo mean, the look-ahead distance, the
      clip; Stanley's whole law but its projection. Being a difference, it also holds what
      the law costs beyond its parts timed alone.
    * random numbers: every ``utpp.kernels.rng.fill_row`` of the step (noise, MC-PP samples,
      measurement, road error).
    * vehicle: ``utpp.kernels.vehicle.step``.
    * noise / meas. / UKF: the paper redraw (``loop.paper_redraw`` minus its projections), or
      the measurement model and filter: measured pose, road error, ``perceived_pose``,
      ``ukf_update_into``, ``cholesky_factor``, process noise and ``ukf_predict_factored``.
    * row + metrics: the row the loop writes for every period (``lateral_at``,
      ``wrap_angle``, the stores) and ``utpp.kernels.metrics.run_metrics_into`` at the end of
      each run, per run-step.

    The *loop overhead* is the total minus the sum of the phases: the state copies and
    branches of the loop, the per-run set-up, and whatever the phases' calls cost more or less
    in the loop than alone (inlining, overlap of independent work).

Floors
    Beside each phase, in parentheses, its floor: a tiny compiled function doing the phase's
    arithmetic and nothing else, on the same recorded inputs, chained the same way: no search
    (the road piece holding the answer is given), no checks for cases that do not occur, no
    work whose result is known (zero columns of a factor, a zero road error), the cheapest
    formula of each quantity that gives the kernel's value to its accuracy. Each floor's
    outputs are compared with the kernels' (the "floors" line of each case: the steering to
    about 1e-9 rad, everything else to rounding).

    * projection: circle: one ``atan2`` (and the wrap) per projection; curve: Newton steps of
      the foot point on the piece holding the answer, from the hint, to the kernel's
      tolerance.
    * look-ahead: per distinct target one circle (or line) intersection with one division and
      one ``sqrt``; the distinct targets are the mean pose's and two per covariance column
      that moves the position (a zero column has the mean's target, a pure heading column the
      mean's target turned). UTPP's intersections are solved in the circle's frame at the
      mean's foot point, as the kernel's ``frame_target`` (one more ``sqrt`` and division per
      row: ``R^2 - c^2`` would cancel on large radii, and the UT weights of about 1e5 turn that
      into 1e-7 rad); one ``cos``/``sin`` pair of the mean's yaw and one per column that also
      turns it. MC-PP: one intersection and one ``cos``/``sin`` pair per sample. Curve, exact:
      Newton steps of ``|c(s) - p| = d_l`` on the piece holding the root, to the kernel's
      tolerance, from ``s0 + d_l`` for the mean pose and from the mean's root for the sigma
      points. Osculating: the circumcircle (or line) of the three waypoints the kernel
      picked (its search excluded) and the intersections.
    * steering law: one ``atan`` per pursuit angle (mean, position sigma points, the two
      turned heading targets, MC-PP's samples), the turned targets' rotation, the sigma
      points' or samples' arithmetic and the (plain) mean; the heading column's ``cos``/``sin``
      only where the factor changes every step (the filter). Stanley: the front axle's
      ``cos``/``sin``, its lateral offset (one ``sqrt``), the road heading from the station,
      the wrap and one ``atan``.
    * random numbers: the same Philox4x64-10 blocks and Box-Muller normals, with a native
      64 x 64 -> 128-bit multiply instead of the 32-bit halves of ``rng._mulhilo``; no road
      error block (its factor is zero in the filter's case; the kernel draws one every step,
      the same numbers for the 20 steps they are held).
    * vehicle: paper update: ``tan``, ``cos``, ``sin`` (the kernel's own formula); exact arc:
      ``tan`` and the ``cos``/``sin`` pairs of half the turn and of the yaw.
    * noise / meas. / UKF: the redraw's lower-triangular factor times ``z`` and the drawn
      pose's lateral offset (circle: one ``sqrt``; curve: the road point and tangent at its
      station), the undrawn pose's offset and the move to the bound where the kernel needs
      them; the filter: the same update (Joseph form) and prediction (7 sigma points moved by
      one exact-arc chord) in registers, the Cholesky factor of the corrected covariance
      computed once for both the controller and the prediction, the sigma points' yaw by the
      addition theorem.
    * row + metrics: the lateral offset and heading error of each row (circle: one ``sqrt``,
      the heading from the station; curve: the road point and tangent and one ``atan2``),
      plain (not compensated) sums and maxima, and the 95th percentile by the kernel's own
      selection.

The last line of each case names the phase with the most time above its floor (the loop
overhead counts as a phase whose floor is 0).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from utpp.cli import main as utpp_main
from utpp.kernels import loop as kl
from utpp.kernels import vehicle as veh
from utpp.kernels.angles import floor_mod, wrap_angle
from utpp.kernels.codes import (
    C_LIMIT,
    C_SAMPLES,
    C_ST_GAIN,
    C_ST_SOFT,
    C_TYPE,
    C_UT_SCALE,
    ControlLaw,
    RoadKind,
    VehicleModel,
)
from utpp.kernels.control import lookahead_distance, steer_law
from utpp.kernels.lookahead import (
    M_SPAN,
    _waypoint_near,
    frame_target,
    local_frame,
    local_model,
    model_target,
    plain_target,
)
from utpp.kernels.metrics import _select, _select_above, run_metrics_into
from utpp.kernels.rng import box_muller, fill_row, normal4, uniform_open
from utpp.kernels.road import curve_eval, lateral_at, piece_of, project
from utpp.kernels.ukf import cholesky_factor, ukf_predict_factored, ukf_update_into
from utpp.sim.config import apply_overrides, dump_config, load_config
from utpp.sim.simulate import LANE_HALF_WIDTH, SETTLE_BAND, loop_data, simulate

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference  # bench/reference.py: the scalar-Python reference
import throughput  # bench/throughput.py: the cases

RECORDED_RUNS = 8  # runs replayed through the phase drivers
MIN_CALL = 0.03  # [s] a timed driver call lasts about this long
TOTAL_PIECES = 4  # the total's runs are timed in this many calls of simulate
PP, UTPP, MCPP, STANLEY = (
    int(c) for c in (ControlLaw.PP, ControlLaw.UTPP, ControlLaw.MCPP, ControlLaw.STANLEY)
)
CURVE = int(RoadKind.CURVE)
EXACT = int(VehicleModel.EXACT)
PAPER_NOISE, MEASUREMENT_NOISE = kl.PAPER_NOISE, kl.MEASUREMENT_NOISE
NOISE, CONTROLLER, MEASUREMENT, ROAD_ERROR = kl.NOISE, kl.CONTROLLER, kl.MEASUREMENT, kl.ROAD_ERROR
PHASES = (
    "projection",
    "look-ahead",
    "steering law",
    "random numbers",
    "vehicle",
    "noise / meas. / UKF",
    "row + metrics",
)


# ------------------------------------------------------------------------- the recorded run


def replay_paper(tab, vehicle, noise, factors, seed, steps, P, ST, D, NEW, Z, FLAG, DRAWN, err):
    """Steps ``k < steps`` of the recorded runs (paper redraw): the moved pose ``NEW``, the
    normals ``Z``, the drawn pose ``DRAWN`` and whether it lies beyond the lateral limit
    (``FLAG``); ``err`` receives the largest differences from the recorded next pose and
    station."""
    model, wheelbase, v0, dt = int(vehicle[kl.V_MODEL]), vehicle[1], vehicle[2], vehicle[3]
    limit = noise[kl.N_LATERAL_LIMIT]
    new, z3, out = np.empty(3), np.empty(3), np.empty(3)
    for r in range(P.shape[0]):
        for k in range(steps):
            x, y, yaw = veh.step(
                model, P[r, k, 0], P[r, k, 1], P[r, k, 2], D[r, k], v0, wheelbase, dt
            )
            new[0], new[1], new[2] = x, y, yaw
            fill_row(seed, r, k, NOISE, z3)
            kl._add_factor(new, factors[1], z3, out)
            s_drawn = project(tab, out[0], out[1], ST[r, k])
            e_drawn, _ = lateral_at(tab, out[0], out[1], s_drawn)
            for c in range(3):
                NEW[r, k, c], Z[r, k, c], DRAWN[r, k, c] = new[c], z3[c], out[c]
            FLAG[r, k] = abs(e_drawn) > limit
            s = kl.paper_redraw(tab, new, factors[1], z3, limit, ST[r, k], out)
            for c in range(3):
                err[0] = max(err[0], abs(out[c] - P[r, k + 1, c]))
            err[1] = max(err[1], abs(s - ST[r, k + 1]))


def replay_ukf(
    tab,
    ctrl,
    vehicle,
    noise,
    factors,
    covs,
    seed,
    steps,
    P,
    ST,
    D,
    OBS,
    COV,
    ZM,
    ZR,
    ZN,
    ZMEAS,
    HINT_Z,
    ZST,
    SEEN,
    OBS_ST,
    FAC,
    NEW,
    PM,
    PC,
    err,
):
    """The measurement model and UKF of the recorded runs, step by step from the recorded
    rows: the normals (``ZM``, ``ZR``, ``ZN``), the measured pose and its projection hint and
    station, the perceived pose, the filtered pose's station and covariance factor, the moved
    pose and the predicted state ``PM``, ``PC`` of each row (row 0: unused). ``err``: the
    largest differences from the recorded filter mean, covariance, next pose and station."""
    model, wheelbase, v0, dt = int(vehicle[kl.V_MODEL]), vehicle[1], vehicle[2], vehicle[3]
    hold = int(noise[kl.N_HOLD])
    alpha, beta, kappa = noise[kl.N_UT_ALPHA], noise[kl.N_UT_BETA], noise[kl.N_UT_KAPPA]
    z3, zmeas, road, origin, seen = np.empty(3), np.empty(3), np.empty(3), np.zeros(3), np.empty(3)
    pose, mean, cov, factor = np.empty(3), np.empty(3), np.empty((3, 3)), np.empty((3, 3))
    work = np.empty((12, 3))
    for r in range(P.shape[0]):
        obs_station = ST[r, 0]
        for k in range(steps + 1):
            for c in range(3):
                pose[c] = P[r, k, c]
            fill_row(seed, r, k, MEASUREMENT, z3)
            ZM[r, k] = z3
            kl._add_factor(pose, factors[2], z3, zmeas)
            HINT_Z[r, k] = obs_station
            z_station = project(tab, zmeas[0], zmeas[1], obs_station)
            fill_row(seed, r, k // hold, ROAD_ERROR, z3)
            ZR[r, k] = z3
            kl._add_factor(origin, factors[3], z3, road)
            kl.perceived_pose(tab, zmeas, z_station, road, seen)
            ZMEAS[r, k], ZST[r, k], SEEN[r, k] = zmeas, z_station, seen
            if k == 0:
                mean[:] = seen
                cov[:, :] = covs[2]
            else:
                mean[:] = PM[r, k]
                cov[:, :] = PC[r, k]
                ukf_update_into(mean, cov, seen, covs[1], alpha, beta, kappa, mean, cov, work)
            for c in range(3):
                err[0] = max(err[0], abs(mean[c] - OBS[r, k, c]))
                for j in range(3):
                    err[1] = max(err[1], abs(cov[c, j] - COV[r, k, c, j]))
            cholesky_factor(cov, factor)
            FAC[r, k] = factor
            obs_station = project(tab, mean[0], mean[1], z_station)
            OBS_ST[r, k] = obs_station
            if k == steps:
                break
            x, y, yaw = veh.step(model, pose[0], pose[1], pose[2], D[r, k], v0, wheelbase, dt)
            NEW[r, k, 0], NEW[r, k, 1], NEW[r, k, 2] = x, y, yaw
            fill_row(seed, r, k, NOISE, z3)
            ZN[r, k] = z3
            kl._add_factor(NEW[r, k], factors[1], z3, pose)
            for c in range(3):
                err[2] = max(err[2], abs(pose[c] - P[r, k + 1, c]))
            err[3] = max(err[3], abs(project(tab, pose[0], pose[1], ST[r, k]) - ST[r, k + 1]))
            ukf_predict_factored(
                mean,
                factor,
                D[r, k],
                v0,
                wheelbase,
                dt,
                EXACT,
                covs[0],
                alpha,
                beta,
                kappa,
                mean,
                cov,
                work,
            )
            PM[r, k + 1] = mean
            PC[r, k + 1] = cov


def law_inputs(tab, ctrl, v0, has_factor, CX, CY, CYAW, CS, FAC, seed, samples, DL, ZMC, SAMP):
    """Per row: the look-ahead distance ``DL``; MC-PP's normals ``ZMC`` and sample poses
    ``SAMP`` (as ``mcpp_angle`` forms them)."""
    R, rows = CX.shape
    zflat = np.empty(3 * max(samples, 1))
    factor = np.empty((3, 3))
    for r in range(R):
        for k in range(rows):
            factor[:, :] = FAC[r, k] if FAC.shape[0] > 1 else FAC[0, 0]
            DL[r, k] = lookahead_distance(
                tab, ctrl, CX[r, k], CY[r, k], CS[r, k], v0, factor, has_factor
            )
            if samples > 0:
                fill_row(seed, r, k, CONTROLLER, zflat)
                for m in range(samples):
                    px, py, pyaw = CX[r, k], CY[r, k], CYAW[r, k]
                    for j in range(3):
                        z = zflat[3 * m + j]
                        ZMC[r, k, m, j] = z
                        px += factor[0, j] * z
                        py += factor[1, j] * z
                        pyaw += factor[2, j] * z
                    SAMP[r, k, m, 0], SAMP[r, k, m, 1], SAMP[r, k, m, 2] = px, py, pyaw


_jit = njit(nogil=True)
replay_paper = _jit(replay_paper)
replay_ukf = _jit(replay_ukf)
law_inputs = _jit(law_inputs)


# ------------------------------------------------------------------------- phase drivers


@_jit
def drive_projection(tab, px, py, hint, out, passes):
    """``project`` of every point from its hint (chained)."""
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(px.shape[0]):
            s = project(tab, px[i] + dep, py[i] + dep, hint[i] + dep)
            out[i] = s
            dep = 0.0 * s
            acc += s
    return acc


_DRIVERS: dict[tuple[int, int, bool, int, int], dict[str, Callable[..., Any]]] = {}


def drivers(law: int, kind: int, use_ukf: bool, model: int, samples: int):
    """The phase drivers of a case, its codes compile-time constants (as in a case block)."""
    key = (law, kind, use_ukf, model, samples)
    if key in _DRIVERS:
        return _DRIVERS[key]

    @_jit
    def drive_law(tab, ctrl, v0, has_factor, cx, cy, cyaw, cs, fac, zmc, out, passes):
        """``steer_law`` of every row (chained)."""
        factor = np.empty((3, 3))
        z = np.empty((max(samples, 1), 3))
        varying = fac.shape[0] > 1
        for a in range(3):
            for b in range(3):
                factor[a, b] = fac[0, a, b]
        acc = 0.0
        dep = 0.0
        for _ in range(passes):
            for i in range(cx.shape[0]):
                if varying:
                    for a in range(3):
                        for b in range(3):
                            factor[a, b] = fac[i, a, b] + dep
                if samples > 0:
                    for m in range(samples):
                        for b in range(3):
                            z[m, b] = zmc[i, m, b]
                a, _ = steer_law(
                    law,
                    tab,
                    ctrl,
                    cx[i] + dep,
                    cy[i] + dep,
                    cyaw[i] + dep,
                    cs[i] + dep,
                    v0,
                    factor,
                    has_factor,
                    z,
                )
                out[i] = a
                dep = 0.0 * a
                acc += a
        return acc

    @_jit
    def drive_lookahead(tab, ctrl, cx, cy, cyaw, cs, dl, fac, samp, out, passes):
        """The target search of the law for every row (chained): ``out[i]`` the sum of the
        targets' lateral coordinates."""
        factor = np.empty((3, 3))
        varying = fac.shape[0] > 1
        for a in range(3):
            for b in range(3):
                factor[a, b] = fac[0, a, b]
        root = math.sqrt(ctrl[C_UT_SCALE])
        acc = 0.0
        dep = 0.0
        for _ in range(passes):
            for i in range(cx.shape[0]):
                x, y, yaw, s0, d = cx[i] + dep, cy[i] + dep, cyaw[i] + dep, cs[i] + dep, dl[i] + dep
                total = 0.0
                if law == PP:
                    _, ty, _, _ = plain_target(tab, x, y, yaw, d, s0)
                    total = ty
                elif law == MCPP:
                    for m in range(samples):
                        px, py, pyaw = samp[i, m, 0] + dep, samp[i, m, 1] + dep, samp[i, m, 2] + dep
                        sk = project(tab, px, py, s0) if tab.kind == CURVE else s0
                        _, ty, _, _ = plain_target(tab, px, py, pyaw, d, sk)
                        total += ty
                elif law == UTPP:  # as utpp_angle: the mean's model, the sigma points' solves
                    if varying:
                        for a in range(3):
                            for b in range(3):
                                factor[a, b] = fac[i, a, b] + dep
                    _, ty0, _, model_ = local_model(tab, x, y, yaw, d, s0)
                    c0, s0_ = math.cos(yaw), math.sin(yaw)
                    branch = model_[5] != 0.0
                    closed_form = model_[0] != M_SPAN
                    total = ty0
                    fx = fy = ux = uy = kappa = 0.0
                    if closed_form:
                        fx, fy, ux, uy, kappa = local_frame(model_, x, y)
                        _, ty, _ = frame_target(fx, fy, ux, uy, kappa, 0.0, 0.0, c0, s0_, d, branch)
                        total += ty
                    for j in range(3):
                        dx, dy, dyaw = root * factor[0, j], root * factor[1, j], root * factor[2, j]
                        if dx == 0.0 and dy == 0.0:
                            continue  # no solve: the mean's target (turned in the law)
                        cd, sd = (1.0, 0.0) if dyaw == 0.0 else (math.cos(dyaw), math.sin(dyaw))
                        for sign in (1.0, -1.0):
                            cy_, sy_ = c0 * cd - sign * s0_ * sd, s0_ * cd + sign * c0 * sd
                            if closed_form:
                                _, ty, _ = frame_target(
                                    fx, fy, ux, uy, kappa, sign * dx, sign * dy, cy_, sy_, d, branch
                                )
                            else:
                                _, ty, _ = model_target(
                                    tab, model_, x + sign * dx, y + sign * dy, cy_, sy_, d
                                )
                            total += ty
                out[i] = total
                dep = 0.0 * total
                acc += total
        return acc

    @_jit
    def drive_random(seed, runs, steps, hold, out, passes):
        """Every ``fill_row`` of the recorded runs' steps (chained through the step)."""
        z3 = np.empty(3)
        zflat = np.empty(3 * max(samples, 1))
        acc = 0.0
        dep = 0
        for _ in range(passes):
            for r in range(runs):
                for k in range(steps + 1):
                    step = k + dep
                    total = 0.0
                    if kind == MEASUREMENT_NOISE:
                        fill_row(seed, r, step, MEASUREMENT, z3)
                        total += z3[0]
                        fill_row(seed, r, step // hold, ROAD_ERROR, z3)
                        total += z3[0]
                    if samples > 0:
                        fill_row(seed, r, step, CONTROLLER, zflat)
                        total += zflat[0]
                    if k < steps:
                        fill_row(seed, r, step, NOISE, z3)
                        total += z3[0]
                    dep = int(0.0 * total)
                    acc += total
        out[0] = acc
        return acc

    @_jit
    def drive_vehicle(wheelbase, v0, dt, poses, steer, out, passes):
        """``vehicle.step`` of every step (chained)."""
        acc = 0.0
        dep = 0.0
        for _ in range(passes):
            for i in range(poses.shape[0]):
                x, y, yaw = veh.step(
                    model,
                    poses[i, 0] + dep,
                    poses[i, 1] + dep,
                    poses[i, 2] + dep,
                    steer[i] + dep,
                    v0,
                    wheelbase,
                    dt,
                )
                out[i, 0], out[i, 1], out[i, 2] = x, y, yaw
                dep = 0.0 * x
                acc += x
        return acc

    @_jit
    def drive_rows(tab, v0, P, ST, D, OBS, FB, COV, params, buf, mout, passes):
        """The rows of the recorded runs as the loop writes them, and each run's metrics."""
        acc = 0.0
        dep = 0.0
        rows = P.shape[1]
        for _ in range(passes):
            for r in range(P.shape[0]):
                for k in range(rows):
                    row = buf[k]
                    x, y, yaw = P[r, k, 0] + dep, P[r, k, 1] + dep, P[r, k, 2] + dep
                    station = ST[r, k] + dep
                    row[kl.R_X], row[kl.R_Y], row[kl.R_YAW] = x, y, yaw
                    row[kl.R_STEER], row[kl.R_COMMAND], row[kl.R_SPEED] = D[r, k], D[r, k], v0
                    row[kl.R_STATION] = station
                    e, psi_r = lateral_at(tab, x, y, station)
                    row[kl.R_LATERAL] = e
                    row[kl.R_HEADING] = wrap_angle(yaw - psi_r)
                    dep = 0.0 * (e + row[kl.R_HEADING])
                    row[kl.R_OBS_X], row[kl.R_OBS_Y] = OBS[r, k, 0], OBS[r, k, 1]
                    row[kl.R_OBS_YAW] = OBS[r, k, 2]
                    row[kl.R_FALLBACK] = FB[r, k]
                    if use_ukf:
                        for a in range(3):
                            for b in range(3):
                                row[kl.R_COV + 3 * a + b] = COV[r, k, a, b]
                n = rows
                run_metrics_into(
                    buf[:n, kl.R_LATERAL],
                    buf[:n, kl.R_HEADING],
                    buf[:n, kl.R_STEER],
                    buf[:n, kl.R_FALLBACK],
                    params[0],
                    params[1],
                    params[2],
                    mout[r],
                )
                dep = 0.0 * mout[r, 0]
                acc += mout[r, 0]
        return acc

    out = {
        "law": drive_law,
        "lookahead": drive_lookahead,
        "random": drive_random,
        "vehicle": drive_vehicle,
        "rows": drive_rows,
    }
    _DRIVERS[key] = out
    return out


@_jit
def drive_redraw(tab, factor, limit, new, z, hint, out, passes):
    """``loop.paper_redraw`` of every step (chained), projections included."""
    mean, zz, o = np.empty(3), np.empty(3), np.empty(3)
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(new.shape[0]):
            mean[0], mean[1], mean[2] = new[i, 0] + dep, new[i, 1] + dep, new[i, 2] + dep
            zz[0], zz[1], zz[2] = z[i, 0], z[i, 1], z[i, 2]
            s = kl.paper_redraw(tab, mean, factor, zz, limit, hint[i] + dep, o)
            out[i, 0], out[i, 1], out[i, 2] = o[0], o[1], o[2]
            dep = 0.0 * (s + o[0] + o[1])
            acc += s
    return acc


@_jit
def drive_ukf(
    tab,
    factors,
    covs,
    noise,
    vehicle,
    steps,
    P,
    ZM,
    ZR,
    ZST,
    PM,
    PC,
    D,
    NEW,
    ZN,
    out_m,
    out_c,
    out_p,
    passes,
):
    """The measurement model and the filter of every row, as the loop calls them (chained):
    the measured pose, the road error, the perceived pose, the update (or the prior at row
    0), the controller's factor, the process noise and the prediction. ``out_m``, ``out_c``:
    the corrected mean and covariance; ``out_p``: the next true pose."""
    wheelbase, v0, dt = vehicle[kl.V_WHEELBASE], vehicle[kl.V_SPEED], vehicle[kl.V_DT]
    alpha, beta, kappa = noise[kl.N_UT_ALPHA], noise[kl.N_UT_BETA], noise[kl.N_UT_KAPPA]
    z3, zmeas, road, origin, seen = np.empty(3), np.empty(3), np.empty(3), np.zeros(3), np.empty(3)
    pose, new, mean, cov = np.empty(3), np.empty(3), np.empty(3), np.empty((3, 3))
    factor, work = np.empty((3, 3)), np.empty((12, 3))
    rows = steps + 1
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(P.shape[0]):
            k = i % rows
            pose[0], pose[1], pose[2] = P[i, 0] + dep, P[i, 1] + dep, P[i, 2] + dep
            z3[0], z3[1], z3[2] = ZM[i, 0], ZM[i, 1], ZM[i, 2]
            kl._add_factor(pose, factors[2], z3, zmeas)
            z3[0], z3[1], z3[2] = ZR[i, 0], ZR[i, 1], ZR[i, 2]
            kl._add_factor(origin, factors[3], z3, road)
            kl.perceived_pose(tab, zmeas, ZST[i] + dep, road, seen)
            if k == 0:
                kl._copy3(seen, mean)
                kl._copy33(covs[2], cov)
            else:
                for a in range(3):
                    mean[a] = PM[i, a] + dep
                    for b in range(3):
                        cov[a, b] = PC[i, a, b] + dep
                ukf_update_into(mean, cov, seen, covs[1], alpha, beta, kappa, mean, cov, work)
            kl._copy3(mean, seen)
            cholesky_factor(cov, factor)
            for a in range(3):
                out_m[i, a] = mean[a]
                for b in range(3):
                    out_c[i, a, b] = cov[a, b]
            if k < steps:
                new[0], new[1], new[2] = NEW[i, 0] + dep, NEW[i, 1] + dep, NEW[i, 2] + dep
                z3[0], z3[1], z3[2] = ZN[i, 0], ZN[i, 1], ZN[i, 2]
                kl._add_factor(new, factors[1], z3, pose)
                ukf_predict_factored(
                    mean,
                    factor,
                    D[i] + dep,
                    v0,
                    wheelbase,
                    dt,
                    EXACT,
                    covs[0],
                    alpha,
                    beta,
                    kappa,
                    mean,
                    cov,
                    work,
                )
                out_p[i, 0], out_p[i, 1], out_p[i, 2] = pose[0], pose[1], pose[2]
            dep = 0.0 * (mean[0] + cov[0, 0] + factor[2, 2] + pose[0])
            acc += mean[0]
    return acc


# ------------------------------------------------------------------------- floors

_M0, _M1 = np.uint64(0xD2E7470EE14C6C93), np.uint64(0xCA5A826395121157)
_W0, _W1 = np.uint64(0x9E3779B97F4A7C15), np.uint64(0xBB67AE8584CAA73B)
_KEY1 = np.uint64(0x5554505000000000)


@intrinsic
def _mul128(typingctx, a, b):
    """Low and high words of the 128-bit product of two uint64 (one ``mul`` instruction)."""
    if a != types.uint64 or b != types.uint64:
        return None
    sig = types.UniTuple(types.uint64, 2)(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        wide = ir.IntType(128)
        p = builder.mul(builder.zext(args[0], wide), builder.zext(args[1], wide))
        lo = builder.trunc(p, ir.IntType(64))
        hi = builder.trunc(builder.lshr(p, ir.Constant(wide, 64)), ir.IntType(64))
        return context.make_tuple(builder, signature.return_type, (lo, hi))

    return sig, codegen


@njit(inline="always")
def _philox_native(c0, c1, c2, c3, k0, k1):
    x0, x1, x2, x3, key0, key1 = c0, c1, c2, c3, k0, k1
    for rnd in range(10):
        if rnd > 0:
            key0 = key0 + _W0
            key1 = key1 + _W1
        lo0, hi0 = _mul128(_M0, x0)
        lo1, hi1 = _mul128(_M1, x2)
        x0, x1, x2, x3 = hi1 ^ x1 ^ key0, lo1, hi0 ^ x3 ^ key1, lo0
    return x0, x1, x2, x3


@njit(inline="always")
def _normal4_native(seed, run, step, stream, block):
    r0, r1, r2, r3 = _philox_native(
        np.uint64(step), np.uint64(block), np.uint64(stream), np.uint64(run), np.uint64(seed), _KEY1
    )
    z0, z1 = box_muller(uniform_open(r0), uniform_open(r1))
    z2, z3 = box_muller(uniform_open(r2), uniform_open(r3))
    return z0, z1, z2, z3


@_jit
def floor_random(seed, runs, steps, row_stream, row_blocks, road_every, out, passes):
    """The Philox blocks of the recorded runs, native multiply: ``row_blocks`` per row of
    stream ``row_stream`` (MC-PP's samples, the measurement), one road error block every
    ``road_every`` rows (0: none), one noise block per step."""
    acc = 0.0
    dep = 0
    for _ in range(passes):
        for r in range(runs):
            for k in range(steps + 1):
                step = k + dep
                total = 0.0
                for b in range(row_blocks):
                    z0, z1, z2, _ = _normal4_native(seed, r, step, row_stream, b)
                    total += z0 + z1 + z2
                if road_every > 0 and k % road_every == 0:
                    z0, z1, z2, _ = _normal4_native(seed, r, step // road_every, ROAD_ERROR, 0)
                    total += z0 + z1 + z2
                if k < steps:
                    z0, z1, z2, _ = _normal4_native(seed, r, step, NOISE, 0)
                    total += z0 + z1 + z2
                dep = int(0.0 * total)
                acc += total
    out[0] = acc
    return acc


@_jit
def check_random(seed, n):
    """Largest difference between the native-multiply normals and ``rng.normal4``."""
    worst = 0.0
    for i in range(n):
        a = _normal4_native(seed, i % 97, i, i % 4, i % 3)
        b = normal4(seed, i % 97, i, i % 4, i % 3)
        for c in range(4):
            worst = max(worst, abs(a[c] - b[c]))
    return worst


@njit(inline="always")
def _circle_hit(x, y, c, s, d, xc, yc, r, sense):
    """Look-ahead point on a circle in the vehicle frame of ``(x, y)`` with heading
    ``(c, s)``: one division and one ``sqrt`` (the ``a`` and ``h`` of the chord divided by the
    centre distance, so that the distance itself is never formed)."""
    dx, dy = xc - x, yc - y
    cx, cy = c * dx + s * dy, -s * dx + c * dy
    c2 = cx * cx + cy * cy
    inv = 1.0 / c2
    a = 0.5 * (c2 + d * d - r * r) * inv
    h2 = d * d * inv - a * a
    if h2 < 0.0:  # does not occur on these runs; correct, not minimal
        cc = math.sqrt(c2)
        t = (cc + r if d > cc + r else cc - r) / cc
        return t * cx, t * cy, True
    h = math.sqrt(h2)
    return a * cx + sense * h * cy, a * cy - sense * h * cx, False


@njit(inline="always")
def _line_hit(x, y, c, s, d, x0, y0, ux, uy):
    dx, dy = x0 - x, y0 - y
    px, py = c * dx + s * dy, -s * dx + c * dy
    vx, vy = ux * c + uy * s, uy * c - ux * s
    off = vx * py - vy * px
    h = math.sqrt(d * d - off * off)
    return -off * vy + h * vx, off * vx + h * vy, False


@njit(inline="always")
def _circle_frame(x, y, xc, yc, r, sense):
    """The circle seen from ``(x, y)``: its foot point relative to ``(x, y)``, unit tangent in
    the travel direction and signed curvature (one ``sqrt``, one division)."""
    qx, qy = xc - x, yc - y
    c = math.sqrt(qx * qx + qy * qy)
    ex, ey = qx / c, qy / c
    return ex * (c - r), ey * (c - r), sense * ey, -sense * ex, sense / r


@njit(inline="always")
def _frame_hit(fx, fy, tx, ty, k, ox, oy, c, s, d):
    """Look-ahead point (vehicle frame, heading ``(c, s)``) of the pose at ``(ox, oy)`` from
    the frame's origin, on the circle of :func:`_circle_frame`: the kernel's ``frame_target``
    (no ``R^2 - c^2`` formed) divided through by ``g^2``, so one division and one ``sqrt``."""
    wx, wy = ox - fx, oy - fy
    wa, wb = wx * tx + wy * ty, wy * tx - wx * ty
    ua, ub = -k * wa, 1.0 - k * wb
    inv = 1.0 / (ua * ua + ub * ub)
    p = 0.5 * (k * (wa * wa + wb * wb + d * d) - 2.0 * wb) * inv  # chord midpoint / g
    hg = math.sqrt(d * d * inv - p * p)  # h / g
    ta, tb = p * ua + hg * ub, p * ub - hg * ua
    qx, qy = ta * tx - tb * ty, ta * ty + tb * tx
    return c * qx + s * qy, c * qy - s * qx


@njit(inline="always")
def _quintic(c, b, t):
    """Value and first derivative in ``t`` of the quintic with coefficients ``c[b:b + 6]``."""
    c0, c1, c2, c3, c4, c5 = c[b], c[b + 1], c[b + 2], c[b + 3], c[b + 4], c[b + 5]
    v = ((((c5 * t + c4) * t + c3) * t + c2) * t + c1) * t + c0
    dv = (((5.0 * c5 * t + 4.0 * c4) * t + 3.0 * c3) * t + 2.0 * c2) * t + c1
    return v, dv


@njit(inline="always")
def _quintic2(c, b, t):
    """Value, first and second derivative in ``t`` of the quintic ``c[b:b + 6]``."""
    c0, c1, c2, c3, c4, c5 = c[b], c[b + 1], c[b + 2], c[b + 3], c[b + 4], c[b + 5]
    v = ((((c5 * t + c4) * t + c3) * t + c2) * t + c1) * t + c0
    dv = (((5.0 * c5 * t + 4.0 * c4) * t + 3.0 * c3) * t + 2.0 * c2) * t + c1
    ddv = ((20.0 * c5 * t + 12.0 * c4) * t + 6.0 * c3) * t + 2.0 * c2
    return v, dv, ddv


@njit(inline="always")
def _road_point(data, ok, oc, oi, piece, s):
    """Point and unit tangent of the curve at station ``s`` on piece ``piece``."""
    ih = data[oi + piece]
    t = (s - data[ok + piece]) * ih
    b = oc + 12 * piece
    x, dx = _quintic(data, b, t)
    y, dy = _quintic(data, b + 6, t)
    v = math.sqrt(dx * dx + dy * dy)
    return x, y, dx / v, dy / v


@njit(inline="always")
def _curve_root(data, ok, oc, oi, piece, x, y, d, s):
    """Root of ``|c(s) - (x, y)|^2 = d^2`` by Newton steps on piece ``piece`` from ``s``, to
    the kernel's tolerance: the root and its road point."""
    knot, ih, b = data[ok + piece], data[oi + piece], oc + 12 * piece
    tol = 8.0 * 2.220446049250313e-16 * max(abs(s), 1.0, abs(x) + abs(y))
    for _ in range(12):
        t = (s - knot) * ih
        px, dx = _quintic(data, b, t)
        py, dy = _quintic(data, b + 6, t)
        rx, ry = px - x, py - y
        step = (rx * rx + ry * ry - d * d) / (2.0 * (rx * dx + ry * dy) * ih)
        s -= step
        if abs(step) <= tol:
            break
    t = (s - knot) * ih
    px, _ = _quintic(data, b, t)
    py, _ = _quintic(data, b + 6, t)
    return s, px, py


@_jit
def floor_projection_circle(xc, yc, r, sense, px, py, hint, out, passes):
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(px.shape[0]):
            a = math.atan2(py[i] + dep - yc, px[i] + dep - xc)
            s = r * floor_mod(sense * a, 2.0 * math.pi)
            out[i] = s
            dep = 0.0 * s
            acc += s
    return acc


@_jit
def floor_projection_curve(data, ok, oc, oi, px, py, hint, piece, out, passes):
    """Newton steps of the foot point on the answer's piece from the hint."""
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(px.shape[0]):
            x, y, p = px[i] + dep, py[i] + dep, piece[i]
            knot, ih, b = data[ok + p], data[oi + p], oc + 12 * p
            u = hint[i] + dep - knot
            tol = 4.0 * 2.220446049250313e-16 * (1.0 / ih + abs(knot) + abs(x) + abs(y))
            for _ in range(12):
                t = u * ih
                X, dX, ddX = _quintic2(data, b, t)
                Y, dY, ddY = _quintic2(data, b + 6, t)
                dx, dy, ddx, ddy = dX * ih, dY * ih, ddX * ih * ih, ddY * ih * ih
                rx, ry = X - x, Y - y
                step = -(rx * dx + ry * dy) / (dx * dx + dy * dy + rx * ddx + ry * ddy)
                u += step
                if abs(step) <= tol:
                    break
            s = knot + u
            out[i] = s
            dep = 0.0 * s
            acc += s
    return acc


@_jit
def floor_lookahead_circle(xc, yc, r, sense, root, cx, cy, cyaw, dl, fac, out, passes):
    """The distinct circle intersections of UTPP's sigma points (module docstring);
    ``out[i]``: the mean's target and the position sigma points' (tx, ty) pairs."""
    varying = fac.shape[0] > 1
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(cx.shape[0]):
            x, y, yaw, d = cx[i] + dep, cy[i] + dep, cyaw[i] + dep, dl[i] + dep
            f = i if varying else 0
            c, s = math.cos(yaw), math.sin(yaw)
            fx, fy, ux, uy, k = _circle_frame(x, y, xc, yc, r, sense)
            tx, ty = _frame_hit(fx, fy, ux, uy, k, 0.0, 0.0, c, s, d)
            out[i, 0], out[i, 1] = tx, ty
            total = ty
            m = 2
            for j in range(3):
                dx, dy = root * (fac[f, 0, j] + dep), root * (fac[f, 1, j] + dep)
                dyaw = root * (fac[f, 2, j] + dep)
                if dx == 0.0 and dy == 0.0:
                    continue
                cd, sd = (1.0, 0.0) if dyaw == 0.0 else (math.cos(dyaw), math.sin(dyaw))
                for sign in (1.0, -1.0):
                    cyw, syw = c * cd - sign * s * sd, s * cd + sign * c * sd
                    tx, ty = _frame_hit(fx, fy, ux, uy, k, sign * dx, sign * dy, cyw, syw, d)
                    out[i, m], out[i, m + 1] = tx, ty
                    m += 2
                    total += ty
            dep = 0.0 * total
            acc += total
    return acc


@_jit
def floor_lookahead_samples(xc, yc, r, sense, samp, dl, out, passes):
    """MC-PP: one ``cos``/``sin`` pair and one circle intersection per sample."""
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(samp.shape[0]):
            d = dl[i] + dep
            total = 0.0
            for m in range(samp.shape[1]):
                yaw = samp[i, m, 2] + dep
                _, ty, _ = _circle_hit(
                    samp[i, m, 0] + dep,
                    samp[i, m, 1] + dep,
                    math.cos(yaw),
                    math.sin(yaw),
                    d,
                    xc,
                    yc,
                    r,
                    sense,
                )
                out[i, m] = ty
                total += ty
            dep = 0.0 * total
            acc += total
    return acc


@_jit
def floor_lookahead_curve(data, ok, oc, oi, cx, cy, cyaw, cs, dl, offsets, pieces, out, passes):
    """Exact look-ahead on the curve: Newton steps on the root's piece, from ``s0 + d_l`` for
    the mean pose (``pieces[i, 0]``) and from the mean's root for each position offset
    ``offsets[j]`` (``pieces[i, 1 + j]``)."""
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(cx.shape[0]):
            x, y, yaw, d = cx[i] + dep, cy[i] + dep, cyaw[i] + dep, dl[i] + dep
            c, s = math.cos(yaw), math.sin(yaw)
            root, px, py = _curve_root(data, ok, oc, oi, pieces[i, 0], x, y, d, cs[i] + dep + d)
            rx, ry = px - x, py - y
            tx, ty = c * rx + s * ry, -s * rx + c * ry
            out[i, 0], out[i, 1] = tx, ty
            total = ty
            for j in range(offsets.shape[0]):
                qx, qy = x + offsets[j, 0], y + offsets[j, 1]
                _, px, py = _curve_root(data, ok, oc, oi, pieces[i, 1 + j], qx, qy, d, root)
                rx, ry = px - qx, py - qy
                tx, ty = c * rx + s * ry, -s * rx + c * ry
                out[i, 2 + 2 * j], out[i, 3 + 2 * j] = tx, ty
                total += ty
            dep = 0.0 * total
            acc += total
    return acc


@_jit
def floor_lookahead_osculating(data, ow, straight, cx, cy, cyaw, dl, offsets, wp, out, passes):
    """The circumcircle (or line) of the three waypoints around ``wp[i]`` and its
    intersections for the mean pose and each position offset."""
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(cx.shape[0]):
            x, y, yaw, d = cx[i] + dep, cy[i] + dep, cyaw[i] + dep, dl[i] + dep
            c, s = math.cos(yaw), math.sin(yaw)
            o = ow + 2 * wp[i]
            bx, by = data[o], data[o + 1]
            ux, uy = data[o - 2] - bx, data[o - 1] - by
            vx, vy = data[o + 2] - bx, data[o + 3] - by
            den = 2.0 * (ux * vy - uy * vx)
            uu, vv = ux * ux + uy * uy, vx * vx + vy * vy
            ox, oy = vy * uu - uy * vv, ux * vv - vx * uu  # the centre from b, times den
            line = (ox * ox + oy * oy) * (straight * straight) >= den * den  # radius >= 1/straight
            sense = -1.0 if den > 0.0 else 1.0
            lx, ly = vx - ux, vy - uy
            rad = 0.0
            if line:
                norm = math.sqrt(lx * lx + ly * ly)
                lx, ly = lx / norm, ly / norm
            else:
                ox, oy = ox / den, oy / den
                rad = math.sqrt(ox * ox + oy * oy)
            total = 0.0
            fx = fy = ux = uy = k = 0.0
            if not line:
                fx, fy, ux, uy, k = _circle_frame(x - bx, y - by, ox, oy, rad, sense)
            for j in range(offsets.shape[0] + 1):
                qx = offsets[j - 1, 0] if j > 0 else 0.0
                qy = offsets[j - 1, 1] if j > 0 else 0.0
                if line:
                    tx, ty, _ = _line_hit(x + qx, y + qy, c, s, d, bx, by, lx, ly)
                else:
                    tx, ty = _frame_hit(fx, fy, ux, uy, k, qx, qy, c, s, d)
                out[i, 2 * j], out[i, 2 * j + 1] = tx, ty
                total += ty
            dep = 0.0 * total
            acc += total
    return acc


@_jit
def floor_law_utpp(wheelbase, scale, limit, targets, npos, dl, fac, out, passes):
    """UTPP's rest: the ``atan`` of the mean's and the position sigma points' targets
    (``targets[i]``: ``(tx, ty)`` pairs, ``npos`` sigma points), the two turned heading
    targets per pure heading column, the UT mean and the clip."""
    varying = fac.shape[0] > 1
    root = math.sqrt(scale)
    cd_c = np.ones(3)
    sd_c = np.zeros(3)
    for j in range(3):
        cd_c[j], sd_c[j] = math.cos(root * fac[0, 2, j]), math.sin(root * fac[0, 2, j])
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(targets.shape[0]):
            d = dl[i] + dep
            k = 2.0 * wheelbase / (d * d)
            tx0, ty0 = targets[i, 0] + dep, targets[i, 1] + dep
            a0 = math.atan(k * ty0)
            total = 0.0
            for m in range(npos):
                total += math.atan(k * (targets[i, 3 + 2 * m] + dep)) - a0
            f = i if varying else 0
            for j in range(3):
                if fac[f, 0, j] == 0.0 and fac[f, 1, j] == 0.0 and fac[f, 2, j] != 0.0:
                    if varying:
                        dyaw = root * (fac[f, 2, j] + dep)
                        cd, sd = math.cos(dyaw), math.sin(dyaw)
                    else:
                        cd, sd = cd_c[j], sd_c[j]
                    total += math.atan(k * (cd * ty0 - sd * tx0)) - a0
                    total += math.atan(k * (cd * ty0 + sd * tx0)) - a0
            a = min(max(a0 + total / (2.0 * scale), -limit), limit)
            out[i] = a
            dep = 0.0 * a
            acc += a
    return acc


@_jit
def floor_law_pp(wheelbase, limit, targets, dl, out, passes):
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(targets.shape[0]):
            d = dl[i] + dep
            a = min(
                max(math.atan(2.0 * wheelbase * (targets[i, 1] + dep) / (d * d)), -limit), limit
            )
            out[i] = a
            dep = 0.0 * a
            acc += a
    return acc


@_jit
def floor_law_mcpp(wheelbase, limit, cx, cy, cyaw, factor, zmc, tys, dl, out, passes):
    """MC-PP's rest: each sample pose (the lower-triangular factor times ``z``), its
    ``atan``, the plain mean and the clip."""
    f00, f10, f11 = factor[0, 0], factor[1, 0], factor[1, 1]
    f20, f21, f22 = factor[2, 0], factor[2, 1], factor[2, 2]
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(tys.shape[0]):
            d = dl[i] + dep
            k = 2.0 * wheelbase / (d * d)
            total = 0.0
            poses = 0.0
            first = 0.0
            x, y, yaw = cx[i] + dep, cy[i] + dep, cyaw[i] + dep
            for m in range(tys.shape[1]):
                z0, z1, z2 = zmc[i, m, 0], zmc[i, m, 1], zmc[i, m, 2]
                poses += (
                    (x + f00 * z0)
                    + (y + f10 * z0 + f11 * z1)
                    + (yaw + f20 * z0 + f21 * z1 + f22 * z2)
                )
                a = math.atan(k * (tys[i, m] + dep))
                if m == 0:
                    first = a
                total += a - first
            a = min(max(first + total / tys.shape[1], -limit), limit)
            out[i] = a
            dep = 0.0 * (a + poses)
            acc += a + poses
    return acc


@_jit
def floor_law_stanley(
    xc, yc, r, sense, wheelbase, gain, soft, v0, limit, cx, cy, cyaw, sf, out, passes
):
    """Stanley but its projection: the front axle, its lateral offset (one ``sqrt``), the
    road heading from the front axle's station, the wrap, one ``atan``, the clip."""
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(cx.shape[0]):
            yaw = cyaw[i] + dep
            fx = cx[i] + dep + wheelbase * math.cos(yaw)
            fy = cy[i] + dep + wheelbase * math.sin(yaw)
            e_f = sense * (r - math.sqrt((fx - xc) ** 2 + (fy - yc) ** 2))
            psi_r = sense * ((sf[i] + dep) / r) + sense * (0.5 * math.pi)
            a = wrap_angle(psi_r - yaw) + math.atan(gain * -e_f / (soft + v0))
            a = min(max(a, -limit), limit)
            out[i] = a
            dep = 0.0 * a
            acc += a
    return acc


@_jit
def floor_vehicle(exact, wheelbase, v0, dt, poses, steer, out, passes):
    """Paper update: ``tan``, ``cos``, ``sin``; exact arc: ``tan`` and the ``cos``/``sin``
    of half the turn and of the yaw."""
    move = v0 * dt
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(poses.shape[0]):
            x, y, yaw = poses[i, 0] + dep, poses[i, 1] + dep, poses[i, 2] + dep
            beta = move * math.tan(steer[i] + dep) / wheelbase
            if exact:
                if beta == 0.0:
                    fwd, left = move, 0.0
                else:
                    sh, ch = math.sin(0.5 * beta), math.cos(0.5 * beta)
                    q = 2.0 * move * sh / beta
                    fwd, left = q * ch, q * sh
                c, s = math.cos(yaw), math.sin(yaw)
                x, y = x + c * fwd - s * left, y + s * fwd + c * left
            else:
                h = yaw + beta
                x, y = x + move * math.cos(h), y + move * math.sin(h)
            yaw += beta
            out[i, 0], out[i, 1], out[i, 2] = x, y, yaw
            dep = 0.0 * x
            acc += x
    return acc


@njit(inline="always")
def _lower(f, z0, z1, z2, x, y, yaw):
    """``(x, y, yaw) + F z`` for a lower-triangular ``F``: six multiply-adds."""
    return (
        x + f[0, 0] * z0,
        y + f[1, 0] * z0 + f[1, 1] * z1,
        yaw + f[2, 0] * z0 + f[2, 1] * z1 + f[2, 2] * z2,
    )


@_jit
def floor_redraw_circle(xc, yc, r, sense, factor, limit, new, z, out, passes):
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(new.shape[0]):
            nx, ny, nyaw = new[i, 0] + dep, new[i, 1] + dep, new[i, 2] + dep
            x, y, yaw = _lower(factor, z[i, 0], z[i, 1], z[i, 2], nx, ny, nyaw)
            rho = math.sqrt((x - xc) ** 2 + (y - yc) ** 2)
            e = sense * (r - rho)
            if abs(e) > limit:
                bound = max(limit, abs(sense * (r - math.sqrt((nx - xc) ** 2 + (ny - yc) ** 2))))
                if abs(e) > bound:
                    q = (r - sense * min(max(e, -bound), bound)) / rho
                    x, y = xc + q * (x - xc), yc + q * (y - yc)
            out[i, 0], out[i, 1], out[i, 2] = x, y, yaw
            dep = 0.0 * (x + y)
            acc += x
    return acc


@_jit
def floor_redraw_curve(
    data, ok, oc, oi, factor, limit, new, z, s_drawn, p_drawn, s_mean, p_mean, out, passes
):
    """The drawn pose's offset from the road point and tangent at its station (the
    projection's result), the undrawn pose's where the drawn one is beyond the limit."""
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(new.shape[0]):
            nx, ny, nyaw = new[i, 0] + dep, new[i, 1] + dep, new[i, 2] + dep
            x, y, yaw = _lower(factor, z[i, 0], z[i, 1], z[i, 2], nx, ny, nyaw)
            px, py, tx, ty = _road_point(data, ok, oc, oi, p_drawn[i], s_drawn[i] + dep)
            e = tx * (y - py) - ty * (x - px)
            if abs(e) > limit:
                qx, qy, ux, uy = _road_point(data, ok, oc, oi, p_mean[i], s_mean[i] + dep)
                bound = max(limit, abs(ux * (ny - qy) - uy * (nx - qx)))
                if abs(e) > bound:
                    e = min(max(e, -bound), bound)
                    x, y = px - e * ty, py + e * tx
            out[i, 0], out[i, 1], out[i, 2] = x, y, yaw
            dep = 0.0 * (x + y + e)
            acc += x
    return acc


@njit(inline="always")
def _chol(a00, a10, a11, a20, a21, a22):
    l00 = math.sqrt(a00)
    i0 = 1.0 / l00
    l10, l20 = a10 * i0, a20 * i0
    l11 = math.sqrt(a11 - l10 * l10)
    i1 = 1.0 / l11
    l21 = (a21 - l20 * l10) * i1
    l22 = math.sqrt(a22 - l20 * l20 - l21 * l21)
    return l00, l10, l11, l20, l21, l22, i0, i1, 1.0 / l22


@_jit
def floor_ukf(
    f1,
    f2,
    rm,
    q,
    p0,
    alpha,
    beta,
    kappa,
    wheelbase,
    v0,
    dt,
    steps,
    P,
    ZM,
    PM,
    PC,
    D,
    NEW,
    ZN,
    out_m,
    out_c,
    out_p,
    out_pm,
    out_pc,
    passes,
):
    """The measurement model and filter in registers (module docstring); the road error is
    zero in this case (checked by the caller), so the perceived pose is the measured one."""
    scale = alpha * alpha * (3.0 + kappa)
    root = math.sqrt(scale)
    w = 1.0 / (2.0 * scale)
    wc0 = (1.0 - 3.0 / scale) + (1.0 - alpha * alpha + beta)
    move = v0 * dt
    r00, r01, r02, r11, r12, r22 = rm[0, 0], rm[0, 1], rm[0, 2], rm[1, 1], rm[1, 2], rm[2, 2]
    rows = steps + 1
    pts = np.empty((7, 3))
    acc = 0.0
    dep = 0.0
    for _ in range(passes):
        for i in range(P.shape[0]):
            k = i % rows
            px, py, pyaw = P[i, 0] + dep, P[i, 1] + dep, P[i, 2] + dep
            z0, z1, z2 = _lower(f2, ZM[i, 0], ZM[i, 1], ZM[i, 2], px, py, pyaw)
            if k == 0:
                m0, m1, m2 = z0, z1, z2
                p00, p01, p02, p11, p12, p22 = (
                    p0[0, 0],
                    p0[0, 1],
                    p0[0, 2],
                    p0[1, 1],
                    p0[1, 2],
                    p0[2, 2],
                )
            else:  # the Kalman update with the identity measurement, Joseph form
                m0, m1, m2 = PM[i, 0] + dep, PM[i, 1] + dep, PM[i, 2] + dep
                a00, a01, a02 = PC[i, 0, 0] + dep, PC[i, 0, 1] + dep, PC[i, 0, 2] + dep
                a11, a12, a22 = PC[i, 1, 1] + dep, PC[i, 1, 2] + dep, PC[i, 2, 2] + dep
                l00, l10, l11, l20, l21, l22, i0, i1, i2 = _chol(
                    a00 + r00, a01 + r01, a11 + r11, a02 + r02, a12 + r12, a22 + r22
                )
                n10 = -l10 * i0 * i1
                n21 = -l21 * i1 * i2
                n20 = -(l20 * i0 + l21 * n10) * i2
                s00, s01, s02 = i0 * i0 + n10 * n10 + n20 * n20, n10 * i1 + n20 * n21, n20 * i2
                s11, s12, s22 = i1 * i1 + n21 * n21, n21 * i2, i2 * i2
                k00 = a00 * s00 + a01 * s01 + a02 * s02
                k01 = a00 * s01 + a01 * s11 + a02 * s12
                k02 = a00 * s02 + a01 * s12 + a02 * s22
                k10 = a01 * s00 + a11 * s01 + a12 * s02
                k11 = a01 * s01 + a11 * s11 + a12 * s12
                k12 = a01 * s02 + a11 * s12 + a12 * s22
                k20 = a02 * s00 + a12 * s01 + a22 * s02
                k21 = a02 * s01 + a12 * s11 + a22 * s12
                k22 = a02 * s02 + a12 * s12 + a22 * s22
                v0_, v1_, v2_ = z0 - m0, z1 - m1, wrap_angle(z2 - m2)
                m0 += k00 * v0_ + k01 * v1_ + k02 * v2_
                m1 += k10 * v0_ + k11 * v1_ + k12 * v2_
                m2 += k20 * v0_ + k21 * v1_ + k22 * v2_
                # (I - K) P, then (I - K) P (I - K)^T + K R K^T, upper triangle
                b00 = a00 - (k00 * a00 + k01 * a01 + k02 * a02)
                b01 = a01 - (k00 * a01 + k01 * a11 + k02 * a12)
                b02 = a02 - (k00 * a02 + k01 * a12 + k02 * a22)
                b10 = a01 - (k10 * a00 + k11 * a01 + k12 * a02)
                b11 = a11 - (k10 * a01 + k11 * a11 + k12 * a12)
                b12 = a12 - (k10 * a02 + k11 * a12 + k12 * a22)
                b20 = a02 - (k20 * a00 + k21 * a01 + k22 * a02)
                b21 = a12 - (k20 * a01 + k21 * a11 + k22 * a12)
                b22 = a22 - (k20 * a02 + k21 * a12 + k22 * a22)
                g00 = k00 * r00 + k01 * r01 + k02 * r02
                g01 = k00 * r01 + k01 * r11 + k02 * r12
                g02 = k00 * r02 + k01 * r12 + k02 * r22
                g10 = k10 * r00 + k11 * r01 + k12 * r02
                g11 = k10 * r01 + k11 * r11 + k12 * r12
                g12 = k10 * r02 + k11 * r12 + k12 * r22
                g20 = k20 * r00 + k21 * r01 + k22 * r02
                g21 = k20 * r01 + k21 * r11 + k22 * r12
                g22 = k20 * r02 + k21 * r12 + k22 * r22
                p00 = (b00 - (b00 * k00 + b01 * k01 + b02 * k02)) + (
                    g00 * k00 + g01 * k01 + g02 * k02
                )
                p01 = (b01 - (b00 * k10 + b01 * k11 + b02 * k12)) + (
                    g00 * k10 + g01 * k11 + g02 * k12
                )
                p02 = (b02 - (b00 * k20 + b01 * k21 + b02 * k22)) + (
                    g00 * k20 + g01 * k21 + g02 * k22
                )
                p11 = (b11 - (b10 * k10 + b11 * k11 + b12 * k12)) + (
                    g10 * k10 + g11 * k11 + g12 * k12
                )
                p12 = (b12 - (b10 * k20 + b11 * k21 + b12 * k22)) + (
                    g10 * k20 + g11 * k21 + g12 * k22
                )
                p22 = (b22 - (b20 * k20 + b21 * k21 + b22 * k22)) + (
                    g20 * k20 + g21 * k21 + g22 * k22
                )
            out_m[i, 0], out_m[i, 1], out_m[i, 2] = m0, m1, m2
            out_c[i, 0, 0], out_c[i, 0, 1], out_c[i, 0, 2] = p00, p01, p02
            out_c[i, 1, 1], out_c[i, 1, 2], out_c[i, 2, 2] = p11, p12, p22
            # the one factor of the corrected covariance: the controller's and the prediction's
            l00, l10, l11, l20, l21, l22, _, _, _ = _chol(p00, p01, p11, p02, p12, p22)
            acc += l22
            if k < steps:
                x, y, yaw = _lower(
                    f1,
                    ZN[i, 0],
                    ZN[i, 1],
                    ZN[i, 2],
                    NEW[i, 0] + dep,
                    NEW[i, 1] + dep,
                    NEW[i, 2] + dep,
                )
                out_p[i, 0], out_p[i, 1], out_p[i, 2] = x, y, yaw
                bt = move * math.tan(D[i] + dep) / wheelbase
                if bt == 0.0:
                    fwd, left = move, 0.0
                else:
                    sh, ch = math.sin(0.5 * bt), math.cos(0.5 * bt)
                    qq = 2.0 * move * sh / bt
                    fwd, left = qq * ch, qq * sh
                cm, sm = math.cos(m2), math.sin(m2)
                # the sigma points m +- the columns of root L, moved by the one chord; their
                # yaw's cos and sin by the addition theorem
                dxs = (root * l00, 0.0, 0.0)
                dys = (root * l10, root * l11, 0.0)
                dws = (root * l20, root * l21, root * l22)
                pts[0, 0], pts[0, 1] = m0 + cm * fwd - sm * left, m1 + sm * fwd + cm * left
                pts[0, 2] = m2 + bt
                for j in range(3):
                    cd, sd = math.cos(dws[j]), math.sin(dws[j])
                    for h in range(2):
                        sign = 1.0 - 2.0 * h
                        cw, sw = cm * cd - sign * sm * sd, sm * cd + sign * cm * sd
                        pts[1 + 2 * j + h, 0] = m0 + sign * dxs[j] + cw * fwd - sw * left
                        pts[1 + 2 * j + h, 1] = m1 + sign * dys[j] + sw * fwd + cw * left
                        pts[1 + 2 * j + h, 2] = m2 + sign * dws[j] + bt
                sx = sy = syw = 0.0
                for j in range(1, 7):
                    sx += pts[j, 0] - pts[0, 0]
                    sy += pts[j, 1] - pts[0, 1]
                    syw += wrap_angle(pts[j, 2] - pts[0, 2])
                n0, n1, n2 = pts[0, 0] + w * sx, pts[0, 1] + w * sy, pts[0, 2] + w * syw
                e00 = e01 = e02 = e11 = e12 = e22 = 0.0
                for j in range(7):
                    wj = wc0 if j == 0 else w
                    d0, d1, d2 = pts[j, 0] - n0, pts[j, 1] - n1, wrap_angle(pts[j, 2] - n2)
                    e00 += wj * d0 * d0
                    e01 += wj * d0 * d1
                    e02 += wj * d0 * d2
                    e11 += wj * d1 * d1
                    e12 += wj * d1 * d2
                    e22 += wj * d2 * d2
                out_pm[i, 0], out_pm[i, 1], out_pm[i, 2] = n0, n1, n2
                out_pc[i, 0], out_pc[i, 1], out_pc[i, 2] = (
                    e00 + q[0, 0],
                    e01 + q[0, 1],
                    e02 + q[0, 2],
                )
                out_pc[i, 3], out_pc[i, 4], out_pc[i, 5] = (
                    e11 + q[1, 1],
                    e12 + q[1, 2],
                    e22 + q[2, 2],
                )
                acc += n0 + e22
                dep = 0.0 * (n0 + e00 + l22 + x)
            else:
                dep = 0.0 * (m0 + l22)
    return acc


@_jit
def floor_rows(
    circle,
    xc,
    yc,
    rad,
    sense,
    data,
    ok,
    oc,
    oi,
    P,
    ST,
    D,
    FB,
    pieces,
    dt,
    settle,
    lane,
    absbuf,
    mout,
    passes,
):
    """Each row's lateral offset and heading error, plain sums and maxima, the 95th
    percentile by the kernel's selection: the metrics of every recorded run."""
    acc = 0.0
    dep = 0.0
    rows = P.shape[1]
    for _ in range(passes):
        for r in range(P.shape[0]):
            s_e = s_psi = s_d = s_r = max_e = max_psi = fb = 0.0
            outside = 0
            last_out = -1
            for k in range(rows):
                x, y, yaw = P[r, k, 0] + dep, P[r, k, 1] + dep, P[r, k, 2] + dep
                station = ST[r, k] + dep
                if circle:
                    e = sense * (rad - math.sqrt((x - xc) ** 2 + (y - yc) ** 2))
                    psi_r = sense * (station / rad) + sense * (0.5 * math.pi)
                else:
                    px, py, tx, ty = _road_point(data, ok, oc, oi, pieces[r, k], station)
                    e = tx * (y - py) - ty * (x - px)
                    psi_r = math.atan2(ty, tx)
                ap = abs(wrap_angle(yaw - psi_r))
                ae = abs(e)
                dep = 0.0 * (e + ap)
                absbuf[k] = ae
                s_e += e * e
                s_psi += ap
                s_d += D[r, k] * D[r, k]
                if k > 0:
                    rate = (D[r, k] - D[r, k - 1]) / dt
                    s_r += rate * rate
                max_e = max(max_e, ae)
                max_psi = max(max_psi, ap)
                if ae > lane:
                    outside += 1
                if ae >= settle:
                    last_out = k
                fb += FB[r, k]
            n = rows
            q = 0.95 * (n - 1)
            i = math.floor(q)
            lower = _select(absbuf, i)
            upper = _select_above(absbuf, i)
            mout[r, 0] = math.sqrt(s_e / n)
            mout[r, 1] = max_e
            mout[r, 2] = lower + (q - i) * (upper - lower)
            mout[r, 3] = s_psi / n
            mout[r, 4] = max_psi
            mout[r, 5] = math.sqrt(s_d / n)
            mout[r, 6] = math.sqrt(s_r / (n - 1))
            settled = last_out < n - 1
            mout[r, 7] = (last_out + 1) * dt if settled else (n - 1) * dt
            mout[r, 8] = 1.0 if settled else 0.0
            mout[r, 9] = outside / n
            mout[r, 10] = fb
            dep = 0.0 * mout[r, 0]
            acc += mout[r, 0]
    return acc


# ------------------------------------------------------------------------- set-up helpers


@_jit
def pieces_of(tab, stations, out):
    for i in range(stations.shape[0]):
        out[i] = piece_of(tab, min(max(stations[i], 0.0), tab.length))


@_jit
def curve_roots(tab, cx, cy, cyaw, cs, dl, offsets, pieces, fallback):
    """The road pieces of the exact look-ahead roots: the mean pose's (``curve_exact``) and
    each position offset's (Newton steps with the piece looked up, from the mean's root)."""
    for i in range(cx.shape[0]):
        x, y, d = cx[i], cy[i], dl[i]
        _, _, fb, st = plain_target(tab, x, y, cyaw[i], d, cs[i])
        fallback[i] = fb
        pieces[i, 0] = piece_of(tab, min(max(st, 0.0), tab.length))
        for j in range(offsets.shape[0]):
            qx, qy = x + offsets[j, 0], y + offsets[j, 1]
            s = st
            for _ in range(30):
                px, py, dx, dy, _, _ = curve_eval(tab, s)
                rx, ry = px - qx, py - qy
                step = (rx * rx + ry * ry - d * d) / (2.0 * (rx * dx + ry * dy))
                s -= step
                if abs(step) < 1e-13:
                    break
            pieces[i, 1 + j] = piece_of(tab, min(max(s, 0.0), tab.length))


@_jit
def osculating_waypoints(tab, cs, dl, out):
    """The waypoint of the kernel's osculating circle (``osculating_model``) of each row."""
    for i in range(cs.shape[0]):
        out[i] = _waypoint_near(tab, cs[i] + dl[i])


# ------------------------------------------------------------------------- one case


class Job:
    """A timed item: ``run(passes)`` returns the seconds it measured; ``per_pass`` run-steps
    in one pass (0: a whole ``simulate`` or ``utpp simulate``, one pass a call)."""

    def __init__(self, run: Callable[[int], float], per_pass: int) -> None:
        self.run, self.per_pass, self.passes, self.best = run, per_pass, 1, math.inf
        self.spread = 0.0  # the range of the timed calls' figures [s]
        self.seen: list[float] = []


def wall(call: Callable[[int], Any]) -> Callable[[int], float]:
    def run(passes: int) -> float:
        began = time.perf_counter()
        call(passes)
        return time.perf_counter() - began

    return run


def driver_job(fn: Callable[..., Any], args: tuple[Any, ...], per_pass: int) -> Job:
    return Job(wall(lambda passes: fn(*args, passes)), per_pass)


def time_jobs(jobs: dict[str, Job], repeat: int) -> None:
    """Best time of each job over ``repeat`` rounds that time every job once (round-robin,
    so that every item sees the same spells of load). Drivers were called once (compiled);
    here their passes are calibrated to about ``MIN_CALL`` seconds a call."""
    for job in jobs.values():
        if job.per_pass:
            job.passes = max(1, round(MIN_CALL / max(job.run(1), 1e-7)))
    for _ in range(repeat):
        for job in jobs.values():
            job.seen.append(job.run(job.passes) / job.passes)
    for job in jobs.values():
        job.best, job.spread = min(job.seen), max(job.seen) - min(job.seen)


class KernelClock:
    """Seconds spent in ``utpp.kernels.loop.simulate_runs`` (the compiled loop) while
    active: the function is wrapped for the time of a ``with`` block (``simulate`` looks it
    up on the module at every chunk)."""

    def __init__(self) -> None:
        self.seconds = 0.0

    def __enter__(self) -> KernelClock:
        self.inner = kl.simulate_runs

        def timed(*args: Any, **kwargs: Any) -> None:
            began = time.perf_counter()
            try:
                self.inner(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - began

        kl.simulate_runs = timed
        return self

    def __exit__(self, *exc: object) -> None:
        kl.simulate_runs = self.inner


def worst(a: Any, b: Any) -> float:
    """Largest absolute difference of two arrays."""
    d = np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    return float(np.max(d)) if d.size else 0.0


def cli_job(path: Path, overrides: dict[str, Any], runs: int, steps: int, tmp: str) -> Job:
    """``utpp simulate FILE --trajectories none`` on the case resized to ``runs`` x ``steps``,
    in-process (each call writes a new folder under ``tmp``): a job measuring its wall time
    minus the time spent in the compiled loop, after one untimed call."""
    config = apply_overrides(
        load_config(path), {**overrides, "simulation.runs": runs, "simulation.steps": steps}
    )
    toml = Path(tmp) / f"case{runs}.toml"
    toml.write_text(dump_config(config), encoding="utf-8")
    calls = iter(range(1 << 30))

    def run(_passes: int) -> float:
        argv = ["simulate", str(toml), "--out", f"{tmp}/out{runs}_{next(calls)}"]
        with KernelClock() as kernel, contextlib.redirect_stdout(io.StringIO()):
            began = time.perf_counter()
            code = utpp_main([*argv, "--trajectories", "none"])
            elapsed = time.perf_counter() - began
        if code != 0:
            raise RuntimeError(f"utpp {' '.join(argv)} exited with {code}")
        return elapsed - kernel.seconds

    run(1)
    return Job(run, 0)


def measure_case(
    name: str, path: Path, overrides: dict[str, Any], runs: int, steps: int, repeat: int
) -> dict[str, Any]:
    """The account of one case: ``phases`` and ``floors`` (ns per run-step, None where the
    case has no such phase), ``total``, ``outside`` and the ``checks`` and ``floor_checks``
    lines."""
    kw = throughput.case_kwargs(path, overrides)
    if "actuator" in kw:
        raise ValueError("an actuator is not part of this account")
    data = loop_data(
        kw["road"],
        kw["controller"],
        kw["vehicle"],
        kw["dt"],
        kw.get("noise"),
        None,
        kw.get("estimator"),
    )
    tab, ctrl, vehicle, noise = data.table, data.ctrl, data.vehicle, data.noise
    factors, covs = data.factors, data.covs
    law, kind = int(ctrl[C_TYPE]), int(noise[kl.N_KIND])
    use_ukf, model = bool(noise[kl.N_UKF] != 0.0), int(vehicle[kl.V_MODEL])
    samples = int(ctrl[C_SAMPLES])
    if kind == kl.NO_NOISE or (kind == MEASUREMENT_NOISE and not use_ukf):
        raise ValueError("this account covers the paper redraw and the measurement model + UKF")
    seed = int(kw["seed"])
    wheelbase, v0, dt = (float(vehicle[i]) for i in (kl.V_WHEELBASE, kl.V_SPEED, kl.V_DT))
    R, S = RECORDED_RUNS, steps
    rows = S + 1
    per = R * S  # run-steps of one pass over the recording
    circle = int(tab.kind) == int(RoadKind.CIRCLE)
    xc, yc, rad, sense = (float(v) for v in tab.data[:4])
    geo = (tab.data, tab.o_knots, tab.o_coef, tab.o_inv_h)
    limit = float(ctrl[C_LIMIT])
    lateral_limit = float(noise[kl.N_LATERAL_LIMIT])
    f1 = np.ascontiguousarray(factors[1])

    def flat(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a.reshape(-1, *a.shape[2:]))

    rec = simulate(**{**kw, "runs": R, "steps": S}, keep_runs=R)
    if rec.rows is not None and np.any(rec.rows != rows):
        raise ValueError(f"{name}: a recorded run ended before {S} steps; use fewer --steps")
    P = np.ascontiguousarray(rec.poses)
    ST = np.ascontiguousarray(rec.station)
    D = np.ascontiguousarray(rec.steer)
    FB = rec.fallback.astype(np.float64)
    COV = np.ascontiguousarray(rec.estimate_cov) if use_ukf else np.zeros((R, rows, 3, 3))
    checks: list[str] = []
    floor_checks: list[str] = []
    jobs: dict[str, Job] = {}

    # --- replay: the inputs of every phase, checked against the recording
    ZMC = np.zeros((R, rows, max(samples, 1), 3))
    SAMP = np.zeros((R, rows, max(samples, 1), 3))
    if use_ukf:
        ZM, ZR, ZN = (np.zeros((R, rows, 3)) for _ in range(3))
        ZMEAS, SEEN, NEW, PM = (np.zeros((R, rows, 3)) for _ in range(4))
        HINT_Z, ZST, OBS_ST = (np.zeros((R, rows)) for _ in range(3))
        FAC, PC = np.zeros((R, rows, 3, 3)), np.zeros((R, rows, 3, 3))
        err = np.zeros(4)
        OBS = np.ascontiguousarray(rec.observed)
        replay_ukf(
            tab,
            ctrl,
            vehicle,
            noise,
            factors,
            covs,
            seed,
            S,
            P,
            ST,
            D,
            OBS,
            COV,
            ZM,
            ZR,
            ZN,
            ZMEAS,
            HINT_Z,
            ZST,
            SEEN,
            OBS_ST,
            FAC,
            NEW,
            PM,
            PC,
            err,
        )
        checks.append(
            f"replayed filter mean {err[0]:.1e}, covariance {err[1]:.1e}, next pose "
            f"{err[2]:.1e}, station {err[3]:.1e}"
        )
        CX, CY, CYAW, CS = OBS[..., 0], OBS[..., 1], OBS[..., 2], OBS_ST
        fac = flat(FAC)
    else:
        NEW, Z, DRAWN = (np.zeros((R, S, 3)) for _ in range(3))
        FLAG = np.zeros((R, S), dtype=np.bool_)
        err = np.zeros(2)
        OBS = P
        replay_paper(tab, vehicle, noise, factors, seed, S, P, ST, D, NEW, Z, FLAG, DRAWN, err)
        checks.append(f"replayed redraw: next pose {err[0]:.1e}, station {err[1]:.1e}")
        CX, CY, CYAW, CS = P[..., 0], P[..., 1], P[..., 2], ST
        FAC = factors[0][None, None]
        fac = np.ascontiguousarray(factors[0][None])
    CX, CY, CYAW, CS = (np.ascontiguousarray(a) for a in (CX, CY, CYAW, CS))
    has_factor = bool(ctrl[0] != 0.0 or use_ukf)
    DL = np.zeros((R, rows))
    law_inputs(
        tab,
        ctrl,
        v0,
        has_factor,
        CX,
        CY,
        CYAW,
        CS,
        np.ascontiguousarray(FAC),
        seed,
        samples,
        DL,
        ZMC,
        SAMP,
    )
    cx, cy, cyaw, cs, dl = (a.reshape(-1) for a in (CX, CY, CYAW, CS, DL))
    zmc, samp = flat(ZMC), flat(SAMP)
    n = cx.shape[0]
    drv = drivers(law, kind, use_ukf, model, samples)
    next_ref = P[:, 1:].reshape(-1, 3)

    # --- the kernels' drivers
    if use_ukf:  # measured pose, filtered pose, true pose: none inside another driver
        after = np.pad(P[:, 1:], ((0, 0), (0, 1), (0, 0)))
        qx = np.stack((ZMEAS[..., 0], OBS[..., 0], after[..., 0]), -1)
        qy = np.stack((ZMEAS[..., 1], OBS[..., 1], after[..., 1]), -1)
        qh = np.stack((HINT_Z, ZST, ST), -1)
        keep = np.ones((R, rows, 3), dtype=bool)
        keep[:, S, 2] = False  # no move after the last row
        proj_x, proj_y, proj_h = qx[keep], qy[keep], qh[keep]
        proj_ref = np.stack((ZST, OBS_ST, np.pad(ST[:, 1:], ((0, 0), (0, 1)))), -1)[keep]
    else:  # the drawn pose, then the undrawn one where the drawn one is beyond the limit
        lists: list[list[float]] = [[], [], [], []]
        i_drawn = np.zeros((R, S), dtype=np.int64)
        i_mean = np.full((R, S), -1, dtype=np.int64)
        for r in range(R):
            for k in range(S):
                entries = [(DRAWN[r, k, 0], DRAWN[r, k, 1], ST[r, k], ST[r, k + 1])]
                i_drawn[r, k] = len(lists[0])
                if FLAG[r, k]:
                    i_mean[r, k] = len(lists[0]) + 1
                    entries.append((NEW[r, k, 0], NEW[r, k, 1], ST[r, k], np.nan))
                for entry in entries:
                    for v, e in zip(lists, entry, strict=True):
                        v.append(float(e))
        proj_x, proj_y, proj_h, proj_ref = (np.array(v) for v in lists)
    proj_out = np.zeros(proj_x.shape[0])
    jobs["projection"] = driver_job(drive_projection, (tab, proj_x, proj_y, proj_h, proj_out), per)
    front_x = cx + wheelbase * np.cos(cyaw)
    front_y = cy + wheelbase * np.sin(cyaw)
    front_out = np.zeros(n)
    if law == STANLEY:
        jobs["projection (law)"] = driver_job(
            drive_projection, (tab, front_x, front_y, cs + wheelbase, front_out), per
        )
    law_out = np.zeros(n)
    jobs["law"] = driver_job(
        drv["law"], (tab, ctrl, v0, has_factor, cx, cy, cyaw, cs, fac, zmc, law_out), per
    )
    if law != STANLEY:
        jobs["look-ahead"] = driver_job(
            drv["lookahead"], (tab, ctrl, cx, cy, cyaw, cs, dl, fac, samp, np.zeros(n)), per
        )
    hold = int(noise[kl.N_HOLD])
    jobs["random numbers"] = driver_job(drv["random"], (seed, R, S, hold, np.zeros(1)), per)
    v_poses = np.ascontiguousarray(P[:, :S].reshape(-1, 3))
    v_steer = np.ascontiguousarray(D[:, :S].reshape(-1))
    v_out = np.zeros((R * S, 3))
    jobs["vehicle"] = driver_job(drv["vehicle"], (wheelbase, v0, dt, v_poses, v_steer, v_out), per)
    out_m, out_p, out_c = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3, 3))
    r_out = np.zeros((R * S, 3))
    if use_ukf:
        jobs["noise"] = driver_job(
            drive_ukf,
            (
                tab,
                factors,
                covs,
                noise,
                vehicle,
                S,
                flat(P),
                flat(ZM),
                flat(ZR),
                flat(ZST),
                flat(PM),
                flat(PC),
                flat(D),
                flat(NEW),
                flat(ZN),
                out_m,
                out_c,
                out_p,
            ),
            per,
        )
    else:
        jobs["noise"] = driver_job(
            drive_redraw,
            (tab, f1, lateral_limit, flat(NEW), flat(Z), flat(ST[:, :S]), r_out),
            per,
        )
    params = np.array([dt, SETTLE_BAND, LANE_HALF_WIDTH])
    mout = np.zeros((R, kl.N_METRICS))
    jobs["rows"] = driver_job(
        drv["rows"],
        (
            tab,
            v0,
            P,
            ST,
            D,
            np.ascontiguousarray(OBS),
            FB,
            COV,
            params,
            np.zeros((rows, kl.R_SIZE)),
            mout,
        ),
        per,
    )
    for job in jobs.values():  # compile, and the outputs for the checks
        job.run(1)
    ok = ~np.isnan(proj_ref)
    checks.append(f"projection {worst(proj_out[ok], proj_ref[ok]):.1e} m")
    checks.append(f"steering {worst(law_out, D.reshape(-1)):.1e} rad")
    checks.append(f"vehicle {worst(v_out, NEW[:, :S].reshape(-1, 3)):.1e} m")
    if use_ukf:
        moved = np.ones((R, rows), dtype=bool)
        moved[:, S] = False
        checks.append(
            f"filter mean {worst(out_m, flat(OBS)):.1e}, covariance {worst(out_c, flat(COV)):.1e}"
            f", next pose {worst(out_p[moved.reshape(-1)], next_ref):.1e}"
        )
    else:
        checks.append(f"redraw {worst(r_out, next_ref):.1e} m")
    ref_metrics = np.stack(
        [np.asarray(c, dtype=float) for c in rec.metrics.as_columns().values()], axis=1
    )
    checks.append(f"metrics {worst(mout, ref_metrics):.1e}")

    # --- floors
    floors: dict[str, Job] = {}
    fp_out = np.zeros(proj_x.shape[0])
    if circle:
        floors["projection"] = driver_job(
            floor_projection_circle, (xc, yc, rad, sense, proj_x, proj_y, proj_h, fp_out), per
        )
        if law == STANLEY:
            floors["projection (law)"] = driver_job(
                floor_projection_circle,
                (xc, yc, rad, sense, front_x, front_y, cs + wheelbase, np.zeros(n)),
                per,
            )
    else:
        pieces = np.zeros(proj_x.shape[0], dtype=np.int64)
        pieces_of(tab, proj_out, pieces)
        floors["projection"] = driver_job(
            floor_projection_curve, (*geo, proj_x, proj_y, proj_h, pieces, fp_out), per
        )
    law_floor = np.zeros(n)
    root = math.sqrt(float(ctrl[C_UT_SCALE]))
    pos_cols = [j for j in range(3) if fac[0, 0, j] != 0.0 or fac[0, 1, j] != 0.0]
    npos = 2 * len(pos_cols) if law == UTPP else 0
    if law == UTPP and any(
        np.any(fac[:, 0, j] != 0.0) or np.any(fac[:, 1, j] != 0.0)
        for j in range(3)
        if j not in pos_cols
    ):
        raise ValueError("the UTPP floor needs the same position columns in every row")
    offsets = np.array(
        [(s * root * fac[0, 0, j], s * root * fac[0, 1, j]) for j in pos_cols for s in (1.0, -1.0)]
    ).reshape(-1, 2)[:npos]
    if law in (PP, UTPP) and not circle and npos and np.any(fac[:, 2, pos_cols] != 0.0):
        raise ValueError("the curve floor needs position columns without a heading part")
    targets = np.zeros((n, 2 + 2 * npos))
    if law == STANLEY:
        floors["law"] = driver_job(
            floor_law_stanley,
            (
                xc,
                yc,
                rad,
                sense,
                wheelbase,
                float(ctrl[C_ST_GAIN]),
                float(ctrl[C_ST_SOFT]),
                v0,
                limit,
                cx,
                cy,
                cyaw,
                front_out,
                law_floor,
            ),
            per,
        )
    elif law == MCPP:
        tys = np.zeros((n, samples))
        floors["look-ahead"] = driver_job(
            floor_lookahead_samples, (xc, yc, rad, sense, samp, dl, tys), per
        )
        floors["law"] = driver_job(
            floor_law_mcpp,
            (
                wheelbase,
                limit,
                cx,
                cy,
                cyaw,
                np.ascontiguousarray(factors[0]),
                zmc,
                tys,
                dl,
                law_floor,
            ),
            per,
        )
    else:
        if circle:
            floors["look-ahead"] = driver_job(
                floor_lookahead_circle,
                (xc, yc, rad, sense, root, cx, cy, cyaw, dl, fac, targets),
                per,
            )
        elif tab.mode == 1:  # osculating
            wp = np.zeros(n, dtype=np.int64)
            osculating_waypoints(tab, cs, dl, wp)
            floors["look-ahead"] = driver_job(
                floor_lookahead_osculating,
                (
                    tab.data,
                    tab.o_wp_xy,
                    float(tab.straight),
                    cx,
                    cy,
                    cyaw,
                    dl,
                    offsets,
                    wp,
                    targets,
                ),
                per,
            )
        else:
            pcs = np.zeros((n, 1 + offsets.shape[0]), dtype=np.int64)
            fbs = np.zeros(n, dtype=np.bool_)
            curve_roots(tab, cx, cy, cyaw, cs, dl, offsets, pcs, fbs)
            if fbs.any():
                raise ValueError("the exact look-ahead floor assumes no fallback rows")
            floors["look-ahead"] = driver_job(
                floor_lookahead_curve, (*geo, cx, cy, cyaw, cs, dl, offsets, pcs, targets), per
            )
        if law == UTPP:
            floors["law"] = driver_job(
                floor_law_utpp,
                (wheelbase, float(ctrl[C_UT_SCALE]), limit, targets, npos, dl, fac, law_floor),
                per,
            )
        else:
            floors["law"] = driver_job(
                floor_law_pp, (wheelbase, limit, targets, dl, law_floor), per
            )
    if use_ukf:
        if np.any(factors[3] != 0.0):
            raise ValueError("the filter's floor assumes no road detection error")
        row_stream, row_blocks = MEASUREMENT, 1
    else:
        row_stream, row_blocks = CONTROLLER, (3 * samples + 3) // 4
    floors["random numbers"] = driver_job(
        floor_random, (seed, R, S, row_stream, row_blocks, 0, np.zeros(1)), per
    )
    fv_out = np.zeros((R * S, 3))
    floors["vehicle"] = driver_job(
        floor_vehicle, (model == EXACT, wheelbase, v0, dt, v_poses, v_steer, fv_out), per
    )
    fr_out = np.zeros((R * S, 3))
    fm, fp, fpm = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    fc, fpc = np.zeros((n, 3, 3)), np.zeros((n, 6))
    if use_ukf:
        alpha, beta, kappa = (float(noise[i]) for i in (kl.N_UT_ALPHA, kl.N_UT_BETA, kl.N_UT_KAPPA))
        floors["noise"] = driver_job(
            floor_ukf,
            (
                f1,
                np.ascontiguousarray(factors[2]),
                np.ascontiguousarray(covs[1]),
                np.ascontiguousarray(covs[0]),
                np.ascontiguousarray(covs[2]),
                alpha,
                beta,
                kappa,
                wheelbase,
                v0,
                dt,
                S,
                flat(P),
                flat(ZM),
                flat(PM),
                flat(PC),
                flat(D),
                flat(NEW),
                flat(ZN),
                fm,
                fc,
                fp,
                fpm,
                fpc,
            ),
            per,
        )
    elif circle:
        floors["noise"] = driver_job(
            floor_redraw_circle,
            (xc, yc, rad, sense, f1, lateral_limit, flat(NEW), flat(Z), fr_out),
            per,
        )
    else:
        s_drawn = proj_out[i_drawn.reshape(-1)]
        im = i_mean.reshape(-1)
        s_mean = np.where(im >= 0, proj_out[np.maximum(im, 0)], 0.0)
        p_drawn, p_mean = np.zeros(R * S, dtype=np.int64), np.zeros(R * S, dtype=np.int64)
        pieces_of(tab, s_drawn, p_drawn)
        pieces_of(tab, s_mean, p_mean)
        floors["noise"] = driver_job(
            floor_redraw_curve,
            (*geo, f1, lateral_limit, flat(NEW), flat(Z), s_drawn, p_drawn, s_mean, p_mean, fr_out),
            per,
        )
    row_pieces = np.zeros(R * rows, dtype=np.int64)
    pieces_of(tab, ST.reshape(-1), row_pieces)
    fmo = np.zeros((R, kl.N_METRICS))
    floors["rows"] = driver_job(
        floor_rows,
        (
            circle,
            xc,
            yc,
            rad,
            sense,
            *geo,
            P,
            ST,
            D,
            FB,
            row_pieces.reshape(R, rows),
            dt,
            params[1],
            params[2],
            np.zeros(rows),
            fmo,
        ),
        per,
    )
    for job in floors.values():
        job.run(1)
    floor_checks.append(f"projection {worst(fp_out, proj_out):.1e} m")
    floor_checks.append(f"steering {worst(law_floor, D.reshape(-1)):.1e} rad")
    floor_checks.append(f"normals {check_random(seed, 4000):.1e}")
    floor_checks.append(f"vehicle {worst(fv_out, v_out):.1e} m")
    if use_ukf:
        up = np.triu_indices(3)
        nxt = np.ones((R, rows), dtype=bool)
        nxt[:, S] = False
        nxt = nxt.reshape(-1)
        pc_next = PC[:, 1:].reshape(-1, 3, 3)[:, up[0], up[1]]
        floor_checks.append(
            f"filter mean {worst(fm, flat(OBS)):.1e}, covariance "
            f"{worst(fc[:, up[0], up[1]], flat(COV)[:, up[0], up[1]]):.1e}, prediction "
            f"{worst(fpm[nxt], PM[:, 1:].reshape(-1, 3)):.1e} / {worst(fpc[nxt], pc_next):.1e}, "
            f"next pose {worst(fp[nxt], next_ref):.1e}"
        )
    else:
        floor_checks.append(f"redraw {worst(fr_out, next_ref):.1e} m")
    floor_checks.append(f"metrics {worst(fmo, ref_metrics):.1e}")

    # --- the whole loop, and the command around it
    simulate(**{**kw, "runs": 16, "steps": 3}, trajectories=False)  # warm
    everything = {f"kernel {k}": v for k, v in jobs.items()}
    everything.update({f"floor {k}": v for k, v in floors.items()})
    if np.ndim(kw["start"]) != 1:
        raise ValueError("the total's pieces need one start pose for every run")
    bounds = [runs * b // TOTAL_PIECES for b in range(TOTAL_PIECES + 1)]
    for lo, hi in itertools.pairwise(bounds):
        if hi > lo:
            piece = {**kw, "runs": hi - lo, "steps": steps, "first_run": lo}
            everything[f"total {lo}"] = Job(
                wall(lambda _p, piece=piece: simulate(**piece, trajectories=False)), 0
            )
    # the reference's seconds per run-step, in windows of 0.1 s
    everything["reference"] = Job(lambda _p: 1.0 / reference.steps_per_second(0.1), 0)
    small = max(1, runs // 8)
    with tempfile.TemporaryDirectory(prefix="utpp-cost-") as tmp:
        for size in (runs, small):
            everything[f"cli {size}"] = cli_job(path, overrides, size, steps, tmp)
        time_jobs(everything, repeat)
    t = {k: v.best for k, v in everything.items()}

    def ns(seconds: float) -> float:
        return 1e9 * seconds / per

    ph: dict[str, float | None] = dict.fromkeys(PHASES)
    fl: dict[str, float | None] = dict.fromkeys(PHASES)
    law_proj = t.get("kernel projection (law)", 0.0)
    ph["projection"] = ns(t["kernel projection"] + law_proj)
    fl["projection"] = ns(t["floor projection"] + t.get("floor projection (law)", 0.0))
    look = t.get("kernel look-ahead", 0.0)
    if law != STANLEY:
        ph["look-ahead"] = ns(look)
        fl["look-ahead"] = ns(t["floor look-ahead"])
    ph["steering law"] = ns(t["kernel law"] - look - law_proj)
    fl["steering law"] = ns(t["floor law"])
    for phase, key in (
        ("random numbers", "random numbers"),
        ("vehicle", "vehicle"),
        ("noise / meas. / UKF", "noise"),
        ("row + metrics", "rows"),
    ):
        ph[phase] = ns(t[f"kernel {key}"])
        fl[phase] = ns(t[f"floor {key}"])
    if not use_ukf:  # the redraw driver's projections are the projection phase's
        ph["noise / meas. / UKF"] = ns(t["kernel noise"] - t["kernel projection"])
    total = 1e9 * sum(v for k, v in t.items() if k.startswith("total ")) / (runs * steps)
    added = (runs - small) * steps
    outside = 1e9 * (t[f"cli {runs}"] - t[f"cli {small}"]) / added if added else math.nan
    spread = everything[f"cli {runs}"].spread + everything[f"cli {small}"].spread
    outside_spread = 1e9 * 0.5 * spread / added if added else math.nan
    return {
        "name": name,
        "total": total,
        "outside": outside,
        "outside_spread": outside_spread,
        "reference": 1.0 / t["reference"],
        "phases": ph,
        "floors": fl,
        "checks": checks,
        "floor_checks": floor_checks,
    }


# ------------------------------------------------------------------------- the table


def cell(value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.0f}" if abs(value) >= 10 else f"{value:.1f}"


def report(accounts: list[dict[str, Any]], runs: int, steps: int, ref: float) -> None:
    """The table, its legend and the line naming each case's phase furthest above its
    floor; ``ref``: the reference's run-steps per second."""
    print()
    print(
        "| case | total ns/step | "
        + " | ".join(PHASES)
        + " | loop overhead | outside the kernel | sum of floors | total / sum of floors "
        "| x reference, one core: as is / at the floors |"
    )
    print("|---|---:|" + "---:|" * (len(PHASES) + 5))
    for a in accounts:
        ph, fl = a["phases"], a["floors"]
        cells = ["-" if ph[p] is None else f"{cell(ph[p])} ({cell(fl[p])})" for p in PHASES]
        measured = sum(v for v in ph.values() if v is not None)
        floors = sum(v for v in fl.values() if v is not None)
        print(
            f"| {a['name']} | {cell(a['total'])} | "
            + " | ".join(cells)
            + f" | {cell(a['total'] - measured)} | {cell(a['outside'])} +- "
            f"{cell(a['outside_spread'])} | {cell(floors)} | {a['total'] / floors:.1f}x | "
            f"{1e9 / a['total'] / ref:.1f}x / {1e9 / floors / ref:.1f}x |"
        )
    print()
    print(
        f"ns per run-step on one core. total: simulate(..., trajectories=False), {runs} runs x "
        f"{steps} steps, 1 thread. Each phase: measured (floor). loop overhead: the total minus "
        "the sum of the phases. outside the kernel: what `utpp simulate FILE --trajectories "
        "none` spends outside the compiled loop, per added run-step (+- half the range of its "
        "rounds). x reference: run-steps per second on one core over the scalar-Python "
        "reference's, as measured and at the sum of the floors."
    )
    print()
    for a in accounts:
        ph, fl = a["phases"], a["floors"]
        above = {p: ph[p] - (fl[p] or 0.0) for p in PHASES if ph[p] is not None}
        above["loop overhead"] = a["total"] - sum(v for v in ph.values() if v is not None)
        top = max(above, key=lambda p: above[p])
        share = above[top] / a["total"]
        print(
            f"- {a['name']}: most above its floor: {top}, {cell(above[top])} ns "
            f"({100 * share:.0f}% of the total)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2000, help="runs of the total (2000)")
    parser.add_argument("--steps", type=int, default=300, help="steps of every run (300)")
    parser.add_argument("--repeat", type=int, default=3, help="timed calls (best of), 3")
    parser.add_argument("--case", default=None, help="only the cases whose name holds NAME")
    args = parser.parse_args()
    repeat, runs, steps = max(1, args.repeat), max(1, args.runs), max(2, args.steps)
    cases = [c for c in throughput.CASES if args.case is None or args.case.lower() in c[0].lower()]
    if not cases:
        names = "; ".join(c[0] for c in throughput.CASES)
        raise SystemExit(f"no case matches {args.case!r}; the cases: {names}")
    numba.set_num_threads(1)
    before = os.getloadavg()[0]
    print(
        f"cost account: {os.cpu_count()}-core machine, load average {before:.2f} at the start; "
        f"{runs} runs x {steps} steps, 1 thread"
    )
    accounts = []
    failed = []
    for name, path, overrides, _ in cases:
        began = time.perf_counter()
        try:
            account = measure_case(name, path, overrides, runs, steps, repeat)
        except Exception as exc:  # report and go on: the other cases still mean something
            failed.append(name)
            print(f"{name}: FAILED ({type(exc).__name__}: {exc})")
            continue
        accounts.append(account)
        print(f"{name} ({time.perf_counter() - began:.0f} s)")
        print("  checks, kernels' drivers vs the recorded run: " + "; ".join(account["checks"]))
        print("  floors vs the kernels: " + "; ".join(account["floor_checks"]))
    if not accounts:
        print("no case was measured")
        return
    ref = max(a["reference"] for a in accounts)
    print()
    print(
        f"reference (bench/reference.py, scalar Python UTPP on the paper's circle): {ref:,.0f} "
        "run-steps/s, the best of its 0.1 s windows in every case's rounds"
    )
    report(accounts, runs, steps, ref)
    after = os.getloadavg()[0]
    print()
    if failed:
        print(f"failed: {'; '.join(failed)}")
    print(f"load average {before:.2f} at the start, {after:.2f} at the end")


if __name__ == "__main__":
    main()
