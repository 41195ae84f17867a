"""Throughput of utpp.engine on the paper's circle, against the targets.

Run with ``python bench/throughput.py [--quick]``. Prints one table: run-steps per second of
PP and UTPP (10,000 runs x 300 steps, metrics only, noise on, with and without the random
numbers), the reference numpy simulator for comparison, the time of one single-pose UTPP
steering call, and the peak memory of a 100,000-run UTPP batch (measured in a fresh
subprocess). JIT compilation is excluded: every measured call is warmed up first. Timings
are the best of a few repetitions, because other processes may share the two cores.
"""

from __future__ import annotations

import argparse
import math
import resource
import subprocess
import sys
import textwrap
import time

import numba
import numpy as np

from utpp import engine
from utpp.controllers import PurePursuit, UnscentedPurePursuit
from utpp.noise import PaperNoise
from utpp.roads import Circle
from utpp.simulate import run_normals, simulate
from utpp.uncertainty import PoseCovariance, SigmaPoints
from utpp.vehicle import Vehicle

ROAD = Circle(0.0, 5.0, 5.0, "ccw")
START = (0.0, 0.5, 0.0)
DT = 0.1
COV = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
NOISE = PaperNoise(COV, lateral_limit=0.5)
VEHICLE = Vehicle(wheelbase=1.0, speed=1.0)
PP = PurePursuit(wheelbase=1.0, lookahead_gain=1.0)
UTPP = UnscentedPurePursuit(PP, COV, SigmaPoints(alpha=0.001))

TARGET_UTPP = 5_000_000
TARGET_PP = 10_000_000
TARGET_STEER_US = 10.0
TARGET_MEMORY = 2 * 1024**3


def best_time(func, repeat: int) -> float:
    """Smallest wall time [s] of ``repeat`` calls of ``func``."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - t0)
    return best


def fast_call(controller, runs: int, steps: int, normals=None):
    return lambda: engine.simulate_fast(
        ROAD,
        controller,
        VEHICLE,
        start=START,
        dt=DT,
        steps=steps,
        runs=runs,
        seed=1,
        noise=NOISE,
        keep_trajectories=False,
        normals=normals,
    )


def reference_call(controller, runs: int, steps: int):
    return lambda: simulate(
        ROAD, controller, VEHICLE, start=START, dt=DT, steps=steps, runs=runs, seed=1, noise=NOISE
    )


@numba.njit(cache=True)
def _steer_many(args, poses, reps):
    total = 0.0
    for r in range(reps):
        p = poses[r % poses.shape[0]]
        angle, _ = engine.utpp_steer_one(args[0], args[1], args[2], p[0], p[1], p[2])
        total += angle
    return total


MEMORY_SCRIPT = textwrap.dedent(
    """
    import math, resource, time
    from utpp import engine
    from utpp.controllers import PurePursuit, UnscentedPurePursuit
    from utpp.noise import PaperNoise
    from utpp.roads import Circle
    from utpp.uncertainty import PoseCovariance, SigmaPoints
    from utpp.vehicle import Vehicle

    def peak():
        # VmHWM belongs to this address space (reset at exec); ru_maxrss is not (Linux keeps
        # the parent's high-water mark across fork + exec).
        try:
            with open("/proc/self/status") as f:
                for line in f:
                    if line.startswith("VmHWM:"):
                        return int(line.split()[1]) * 1024
        except OSError:
            pass
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

    cov = PoseCovariance.from_std(0.0, 0.1, math.radians(10.0))
    ctrl = UnscentedPurePursuit(PurePursuit(1.0, 1.0), cov, SigmaPoints(alpha=0.001))
    kw = dict(start=(0.0, 0.5, 0.0), dt=0.1, seed=1, noise=PaperNoise(cov, 0.5),
              keep_trajectories=False)
    road, vehicle = Circle(0.0, 5.0, 5.0, "ccw"), Vehicle(1.0, 1.0)
    engine.simulate_fast(road, ctrl, vehicle, steps=3, runs=200, **kw)  # warm up (JIT cache)
    before = peak()
    t0 = time.perf_counter()
    m = engine.simulate_fast(road, ctrl, vehicle, steps={steps}, runs={runs}, **kw)
    elapsed = time.perf_counter() - t0
    print(before, peak(), elapsed, m.runs)
    """
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke run")
    opts = parser.parse_args()
    runs, steps, big_runs, repeat = 10_000, 300, 100_000, 3
    ref_runs = 10_000
    if opts.quick:
        runs, steps, big_runs, repeat, ref_runs = 1_000, 100, 5_000, 1, 500
    run_steps = runs * steps

    backend = engine.math_backend()
    print(
        f"utpp.engine on {numba.get_num_threads()} threads; numpy {np.__version__}, "
        f"numba {numba.__version__}"
    )
    print(
        "elementary functions: " + ", ".join(f"{k}: {v.split(' (')[0]}" for k, v in backend.items())
    )
    print(f"paper circle, noise on, alpha = 0.001, {runs:,} runs x {steps} steps, metrics only")
    print()

    rows: list[tuple[str, str, str, str]] = []

    def row(name: str, value: str, target: str = "", ok: bool | None = None) -> None:
        rows.append((name, value, target, "" if ok is None else ("OK" if ok else "MISS")))

    # --- peak memory of a big batch, in a fresh process (started first, while this one is small)
    code = MEMORY_SCRIPT.format(runs=big_runs, steps=steps)
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    mem_out, _ = child.communicate()
    if child.returncode:
        raise SystemExit(f"memory subprocess failed with exit code {child.returncode}")
    before, peak, elapsed, _ = mem_out.split()

    # --- run-steps per second
    normals = engine.run_normals_fast(1, runs, steps)
    t_rng = best_time(lambda: engine.run_normals_fast(1, runs, steps, out=normals), repeat)
    for name, ctrl, target in (("PP", PP, TARGET_PP), ("UTPP", UTPP, TARGET_UTPP)):
        fast_call(ctrl, 64, 3)()  # warm-up: JIT compilation or cache load
        fast_call(ctrl, 64, 3, normals[:64, :3])()
        t_all = best_time(fast_call(ctrl, runs, steps), repeat)
        t_given = best_time(fast_call(ctrl, runs, steps, normals), repeat)
        rate = run_steps / t_all
        row(
            f"{name} run-steps/s, incl. random numbers",
            f"{rate:,.0f}",
            f">= {target:,}",
            rate >= target,
        )
        row(f"{name} run-steps/s, excl. random numbers (*)", f"{run_steps / (t_all - t_rng):,.0f}")
        row(f"{name} run-steps/s, normals pre-drawn (**)", f"{run_steps / t_given:,.0f}")
        ref = reference_call(ctrl, ref_runs, steps)
        t_ref = best_time(ref, 1)
        row(f"{name} reference numpy simulate, run-steps/s", f"{ref_runs * steps / t_ref:,.0f}")
    row("random numbers alone (engine), normals/s", f"{3 * run_steps / t_rng:,.0f}")
    t_ref_rng = best_time(lambda: run_normals(1, ref_runs, steps), 1)
    row("random numbers alone (run_normals), normals/s", f"{3 * ref_runs * steps / t_ref_rng:,.0f}")

    # --- one single-pose UTPP steering call
    args = engine.steer_one_args(ROAD, UTPP, VEHICLE.speed)
    pose = np.array(START)
    engine.utpp_steer_one(*args, *START)
    reps = 20_000 if not opts.quick else 2_000
    x, y, yaw = START
    t_py = (
        best_time(lambda: [engine.utpp_steer_one(*args, x, y, yaw) for _ in range(reps)], repeat)
        / reps
    )
    poses = np.array([START, (0.1, 0.4, 0.05), (-0.2, 0.6, -0.1)])
    _steer_many(args, poses, 10)
    reps_jit = 1_000_000 if not opts.quick else 100_000
    t_jit = best_time(lambda: _steer_many(args, poses, reps_jit), repeat) / reps_jit
    UTPP.steer(ROAD, pose, 1.0)
    reps_ref = 2_000 if not opts.quick else 200
    t_ref = best_time(lambda: [UTPP.steer(ROAD, pose, 1.0) for _ in range(reps_ref)], 1) / reps_ref
    row(
        "UTPP single-pose steer, call from Python [us]",
        f"{t_py * 1e6:.2f}",
        f"<= {TARGET_STEER_US:g}",
        t_py * 1e6 <= TARGET_STEER_US,
    )
    row(
        "UTPP single-pose steer, from compiled code [us]",
        f"{t_jit * 1e6:.3f}",
        f"<= {TARGET_STEER_US:g}",
        t_jit * 1e6 <= TARGET_STEER_US,
    )
    row("UTPP single-pose steer, reference .steer [us]", f"{t_ref * 1e6:.1f}")

    row(
        f"{big_runs:,}-run x {steps} UTPP batch, peak RSS [MiB]",
        f"{int(peak) / 2**20:,.0f}",
        f"< {TARGET_MEMORY / 2**30:g} GiB",
        int(peak) < TARGET_MEMORY,
    )
    row("  of which before the batch (imports, JIT) [MiB]", f"{int(before) / 2**20:,.0f}")
    row(f"  {big_runs:,}-run batch, run-steps/s", f"{big_runs * steps / float(elapsed):,.0f}")
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    head = ("measurement", "value", "target", "")
    widths = [max(w, len(h)) for w, h in zip(widths, head, strict=True)]
    line = "  ".join(
        [head[0].ljust(widths[0]), head[1].rjust(widths[1]), head[2].ljust(widths[2]), head[3]]
    )
    print(line)
    print("-" * len(line))
    for name, value, target, status in rows:
        print(
            "  ".join(
                [name.ljust(widths[0]), value.rjust(widths[1]), target.ljust(widths[2]), status]
            )
        )
    print()
    print("(*)  total time minus the time of drawing the same normals alone (run_normals_fast)")
    print("(**) normals passed in as a (runs, steps, 3) array, read with a stride of steps*24 B")
    print(f"this process's own peak RSS: {own / 2**20:,.0f} MiB")


if __name__ == "__main__":
    main()
