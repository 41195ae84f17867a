"""Steps per second of the Gymnasium vector environment, as a ratio to the scalar-Python UTPP.

Run with ``python bench/gym_throughput.py [--envs 1024] [--calls 300] [--repeat 3]``. The
vector environment is ``gymnasium.make_vec("utpp/PathTracking-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` on ``examples/paper_circle_utpp.toml`` (UTPP with
the paper's noise, 300 steps per episode, so every sub-environment also autoresets during
the timing), stepped with ``action="residual"`` and zero actions: every environment step is
a full closed-loop period with UTPP's steering, the noise and the observation. The figure is
``N * calls / wall time`` of ``calls`` ``step()`` calls, best of ``--repeat``, after one
untimed warm-up episode (numba's compilation or cache load is excluded); it includes the
Python side of every call (the action check, the observation, reward and flag copies and
the ``info`` dict). It is divided by the run-steps per second of the plain scalar Python
transcription of UTPP on the paper's circle (``bench/reference.py``), measured in the same
process before and after (their mean), as ``bench/throughput.py`` does. The bar is the
issue's: at least 30x with N = 1024.

The scalar environment (``gymnasium.make``, one vehicle, with Gymnasium's checking wrappers)
is timed too, for information (no bar).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import gymnasium
import numba
import numpy as np

import utpp.envs  # noqa: F401  (registers utpp/PathTracking-v0)

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference  # bench/reference.py, beside this file

from utpp.sim.examples import EXAMPLES

ROOT = Path(__file__).resolve().parents[1]
CIRCLE = EXAMPLES / "paper_circle_utpp.toml"
BAR = 30.0


def vector_rate(num_envs: int, calls: int, repeat: int) -> float:
    """Environment steps per second of the vector environment (best of ``repeat``)."""
    envs = gymnasium.make_vec(
        "utpp/PathTracking-v0",
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        config=str(CIRCLE),
        action="residual",
    )
    actions = np.zeros((num_envs, 1))
    envs.reset(seed=0)
    for _ in range(301):  # warm-up: one episode and its autoreset
        envs.step(actions)
    best = math.inf
    for _ in range(repeat):
        began = time.perf_counter()
        for _ in range(calls):
            envs.step(actions)
        best = min(best, time.perf_counter() - began)
    envs.close()
    return num_envs * calls / best


def scalar_rate(seconds: float) -> float:
    """Steps per second of one environment made by ``gymnasium.make``, over ``seconds``."""
    env = gymnasium.make("utpp/PathTracking-v0", config=str(CIRCLE), action="residual")
    action = np.zeros(1)
    env.reset(seed=0)
    for _ in range(50):
        env.step(action)
    steps = 0
    env.reset(seed=1)
    began = time.perf_counter()
    while time.perf_counter() - began < seconds:
        _, _, terminated, truncated, _ = env.step(action)
        steps += 1
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - began
    return steps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=1024, help="number of environments N")
    parser.add_argument("--calls", type=int, default=300, help="step() calls per timing")
    parser.add_argument("--repeat", type=int, default=3, help="timings (best of)")
    parser.add_argument("--seconds", type=float, default=1.0, help="reference timing [s]")
    args = parser.parse_args()

    print(
        f"gym throughput: utpp/PathTracking-v0 on the paper circle (UTPP, paper noise), "
        f"{numba.get_num_threads()} threads"
    )
    ref_before = reference.steps_per_second(args.seconds)
    vec = vector_rate(max(1, args.envs), max(1, args.calls), max(1, args.repeat))
    one = scalar_rate(args.seconds)
    ref_after = reference.steps_per_second(args.seconds)
    ref = reference.bracketed_rate(ref_before, ref_after)
    print()
    print("| case | env steps/s | ratio | bar | result |")
    print("|---|---:|---:|---:|---|")
    ratio = vec / ref
    ok = ratio >= BAR
    print(
        f"| vector env, N = {args.envs}, one compiled call per step | {vec:,.0f} | "
        f"{ratio:.1f}x | >= {BAR:g}x | {'pass' if ok else 'FAIL'} |"
    )
    name = "scalar env (gymnasium.make, checking wrappers)"
    print(f"| {name} | {one:,.0f} | {one / ref:.2f}x | - | - |")
    print()
    print("bar passed" if ok else "bar FAILED")


if __name__ == "__main__":
    main()
