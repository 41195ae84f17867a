"""Learn a linear residual on top of UTPP with the cross-entropy method, on the vector env.

Run: ``python examples/gym_residual.py [--generations 12] [--population 32] [--episodes 16]
[--eval 200] [--rate-weight 0.01]``. The environment is ``utpp/PathTracking-v0`` on the
paper's circle (the bundled ``paper_circle_utpp.toml``: UTPP, the paper's noise, 300 steps of
0.1 s) with
``action="residual"``: the action is added to UTPP's steering. The policy is linear in the
observation's lateral offset, heading error and curvature at the pose, plus a constant:
``a = theta . (e, psi, kappa_0, 1)`` [rad]. Dependencies: numpy and utpp only.

Training: the cross-entropy method (a Gaussian over theta; every generation ``population``
candidates, each on the same ``episodes`` training seeds -- common random numbers, so
candidates are compared on the same noise -- all ``population x episodes`` episodes in one
vector environment; the best quarter refits the Gaussian). The score is the mean episode
return (the reward ``-(e^2 + w_rate rate^2)``, ``w_rate`` = ``--rate-weight``, default the
environment's 0.01).

Evaluation on held-out seeds (never used in training): the learned residual, UTPP (zero
residual) and PP (``controller.type = "pp"``, zero residual), every episode ``k`` on seed
``10**6 + k`` for all three, so the noise is the same (common random numbers, as ``utpp
compare``). Per-episode RMS of the true lateral offset over the 300 steps and the return,
with 95% paired t-intervals of the differences (:func:`utpp.study.stats.paired_difference_ci`).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from utpp.envs import PathTrackingVectorEnv
from utpp.sim.examples import EXAMPLES
from utpp.study.stats import mean_ci, paired_difference_ci

CONFIG = EXAMPLES / "paper_circle_utpp.toml"
FEATURES = ("lateral [m]", "heading_error [rad]", "curvature [1/m]", "1")
HELD_OUT = 10**6  # first evaluation seed; training seeds are below 10**5


def features(obs: np.ndarray) -> np.ndarray:
    """``(N, 4)``: lateral offset, heading error, curvature at the pose, 1."""
    return np.column_stack([obs[:, 0], obs[:, 1], obs[:, 6], np.ones(len(obs))])


def episodes(
    envs: PathTrackingVectorEnv, thetas: np.ndarray, seeds: list[int]
) -> tuple[np.ndarray, np.ndarray]:
    """One episode per sub-environment with its own ``theta`` (rows of ``thetas``): the
    return and the RMS true lateral offset [m] of each, up to its end (termination or the
    300 steps)."""
    n = envs.num_envs
    obs, _ = envs.reset(seed=seeds)
    total = np.zeros(n)
    squares = np.zeros(n)
    count = np.zeros(n)
    alive = np.ones(n, dtype=bool)
    while alive.any():
        actions = np.einsum("ij,ij->i", features(obs), thetas)
        obs, reward, terminated, truncated, info = envs.step(actions[:, None])
        total += np.where(alive, reward, 0.0)
        squares += np.where(alive, info["lateral_true"] ** 2, 0.0)
        count += alive
        alive &= ~(terminated | truncated)
    return total, np.sqrt(squares / count)


def train(
    generations: int, population: int, n_episodes: int, rate_weight: float, rng: np.random.Generator
):
    """The cross-entropy method; returns the final mean theta and a log per generation."""
    envs = PathTrackingVectorEnv(
        population * n_episodes, CONFIG, action="residual", rate_weight=rate_weight
    )
    mean = np.zeros(len(FEATURES))
    std = np.array([0.5, 0.5, 0.5, 0.05])
    elite = max(2, population // 4)
    log = []
    for g in range(generations):
        candidates = mean + std * rng.standard_normal((population, len(FEATURES)))
        seeds = [int(s) for s in rng.integers(0, 10**5, size=n_episodes)]
        returns, _ = episodes(envs, np.repeat(candidates, n_episodes, axis=0), seeds * population)
        score = returns.reshape(population, n_episodes).mean(axis=1)
        best = np.argsort(score)[-elite:]
        mean = candidates[best].mean(axis=0)
        std = candidates[best].std(axis=0) + 1e-3
        log.append((g, float(score.max()), float(score.mean())))
        print(f"generation {g:2d}: best {score.max():8.3f}, mean {score.mean():8.3f}, "
              f"theta {np.array2string(mean, precision=4)}")  # fmt: skip
    return mean, log


def evaluate(
    theta: np.ndarray, n_eval: int, rate_weight: float
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Returns and RMS lateral offsets on the held-out seeds for the three controllers."""
    seeds = [HELD_OUT + k for k in range(n_eval)]
    out = {}
    for name, overrides, th in (
        ("UTPP + learned residual", {}, theta),
        ("UTPP", {}, np.zeros_like(theta)),
        ("PP", {"controller.type": "pp"}, np.zeros_like(theta)),
    ):
        envs = PathTrackingVectorEnv(
            n_eval, CONFIG, action="residual", rate_weight=rate_weight, overrides=overrides
        )
        out[name] = episodes(envs, np.tile(th, (n_eval, 1)), seeds)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=12)
    parser.add_argument("--population", type=int, default=32)
    parser.add_argument("--episodes", type=int, default=16, help="training seeds per generation")
    parser.add_argument("--eval", type=int, default=200, help="held-out evaluation episodes")
    parser.add_argument("--seed", type=int, default=0, help="seed of the search itself")
    parser.add_argument(
        "--rate-weight", type=float, default=0.01, help="w_rate of the reward (default 0.01)"
    )
    args = parser.parse_args()

    began = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    theta, _ = train(args.generations, args.population, args.episodes, args.rate_weight, rng)
    trained = time.perf_counter()
    results = evaluate(theta, args.eval, args.rate_weight)
    done = time.perf_counter()

    print()
    print(
        "learned residual a = "
        + " + ".join(f"{t:+.4f} {f}" for t, f in zip(theta, FEATURES, strict=True))
    )
    last = HELD_OUT + args.eval - 1
    print(f"held-out evaluation: {args.eval} episodes on seeds {HELD_OUT}..{last}, the same "
          "seeds for every controller (common random numbers)")  # fmt: skip
    print()
    print("| controller | RMS lateral [m], mean [95% CI] | return, mean [95% CI] |")
    print("|---|---|---|")
    for name, (ret, rms) in results.items():
        print(f"| {name} | {mean_ci(rms).format(4)} | {mean_ci(ret).format(2)} |")
    print()
    print("| difference (paired) | RMS lateral [m] | return | excludes 0 |")
    print("|---|---|---|---|")
    ret_l, rms_l = results["UTPP + learned residual"]
    for other in ("UTPP", "PP"):
        ret_o, rms_o = results[other]
        d_rms = paired_difference_ci(rms_l, rms_o)
        d_ret = paired_difference_ci(ret_l, ret_o)
        excl = "yes" if not d_rms.contains(0.0) else "no"
        print(f"| learned - {other} | {d_rms.format(4)} | {d_ret.format(2)} | RMS: {excl} |")
    print()
    print(f"time: training {trained - began:.1f} s ({args.generations} generations x "
          f"{args.population * args.episodes} episodes x 300 steps), evaluation "
          f"{done - trained:.1f} s, total {done - began:.1f} s")  # fmt: skip


if __name__ == "__main__":
    main()
