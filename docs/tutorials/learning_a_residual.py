# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Learning a residual with the Gymnasium environment
#
# `import utpp.envs` registers `utpp/PathTracking-v0`: any experiment file as a Gymnasium
# environment. With `action="residual"` the action is a correction added to the configured
# controller's steering. This page learns a tiny residual on top of UTPP on the paper's circle
# (4 parameters, linear in the lateral offset, the heading error and the curvature, plus a
# constant) with the cross-entropy method, then evaluates it on **held-out seeds** against
# UTPP and PP on common random numbers. It is kept small: **8 generations of 16 candidates on 8
# training seeds**, **100 held-out episodes** (a few seconds; `examples/gym_residual.py` is the
# full script, and [the Gymnasium page](../gym.md) reports its results).

# %%
# %matplotlib inline
import gymnasium
import matplotlib.pyplot as plt
import numpy as np

import utpp
import utpp.envs
from utpp.sim.examples import EXAMPLES

CONFIG = EXAMPLES / "paper_circle_utpp.toml"
env = gymnasium.make(utpp.envs.ENV_ID, config=CONFIG, action="residual")
obs, info = env.reset(seed=0)
print(
    {name: round(float(v), 3) for name, v in zip(utpp.envs.observation_names(), obs, strict=True)}
)
obs, reward, terminated, truncated, info = env.step([0.0])  # a zero residual: UTPP itself
print(f"reward {reward:.4f}, true offset {info['lateral_true']:.4f} m")

# %% [markdown]
# ## Episodes in one vectorized call
#
# `PathTrackingVectorEnv` (what `gymnasium.make_vec(..., vectorization_mode="vector_entry_point")`
# builds) steps all its environments in one compiled call. Each sub-environment here runs the
# linear residual `a = theta . (e, psi, kappa, 1)` with its own `theta`. The reward is
# `-(e^2 + w_rate rate^2)`; `rate_weight=0` trains on the offset alone.


# %%
def features(obs: np.ndarray) -> np.ndarray:
    """Lateral offset [m], heading error [rad], curvature at the pose [1/m], 1."""
    return np.column_stack([obs[:, 0], obs[:, 1], obs[:, 6], np.ones(len(obs))])


def episodes(envs, thetas: np.ndarray, seeds: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """One episode per sub-environment: the return and the RMS true lateral offset [m].

    Actions are clipped to the action space (the steering bound): one outside is refused."""
    limit = float(envs.single_action_space.high[0])
    obs, _ = envs.reset(seed=seeds)
    n = envs.num_envs
    total, squares, count = np.zeros(n), np.zeros(n), np.zeros(n)
    alive = np.ones(n, dtype=bool)
    while alive.any():
        action = np.clip(np.einsum("ij,ij->i", features(obs), thetas), -limit, limit)
        obs, reward, terminated, truncated, info = envs.step(action[:, None])
        total += np.where(alive, reward, 0.0)
        squares += np.where(alive, info["lateral_true"] ** 2, 0.0)
        count += alive
        alive &= ~(terminated | truncated)
    return total, np.sqrt(squares / count)


# %% [markdown]
# ## Training: the cross-entropy method on training seeds
#
# Every generation draws 16 candidate `theta` from a Gaussian, runs each on the same 8 training
# seeds (common random numbers, so candidates are compared on the same noise), and refits the
# Gaussian to the best quarter. Training seeds are below 10^5; the held-out seeds start at 10^6.

# %%
GENERATIONS, POPULATION, TRAIN_SEEDS, HELD_OUT, EVAL = 8, 16, 8, 10**6, 100
rng = np.random.default_rng(0)
envs = utpp.envs.PathTrackingVectorEnv(
    POPULATION * TRAIN_SEEDS, CONFIG, action="residual", rate_weight=0.0
)
mean, std = np.zeros(4), np.array([0.5, 0.5, 0.5, 0.05])
history = []
for _ in range(GENERATIONS):
    candidates = mean + std * rng.standard_normal((POPULATION, 4))
    seeds = [int(s) for s in rng.integers(0, 10**5, size=TRAIN_SEEDS)]
    returns, _ = episodes(envs, np.repeat(candidates, TRAIN_SEEDS, axis=0), seeds * POPULATION)
    score = returns.reshape(POPULATION, TRAIN_SEEDS).mean(axis=1)
    best = np.argsort(score)[-POPULATION // 4 :]
    mean, std = candidates[best].mean(axis=0), candidates[best].std(axis=0) + 1e-3
    history.append((score.max(), score.mean()))
theta = mean
print("theta =", np.round(theta, 4))

# %% [markdown]
# ## Evaluation on held-out seeds
#
# Episode k of every controller runs on seed 10^6 + k: the learned residual on UTPP, UTPP with
# a zero residual, and PP (`controller.type = "pp"` as an override) with a zero residual.

# %%
held_out = [HELD_OUT + k for k in range(EVAL)]
results = {}
for name, overrides, weights in (
    ("UTPP + residual", {}, theta),
    ("UTPP", {}, np.zeros(4)),
    ("PP", {"controller.type": "pp"}, np.zeros(4)),
):
    evaluation = utpp.envs.PathTrackingVectorEnv(
        EVAL, CONFIG, action="residual", rate_weight=0.0, overrides=overrides
    )
    results[name] = episodes(evaluation, np.tile(weights, (EVAL, 1)), held_out)[1]

for other in ("UTPP", "PP"):
    d = utpp.paired_difference_ci(results["UTPP + residual"], results[other])
    print(
        f"residual - {other}: RMS lateral {1e3 * d.mean:+.1f} [{1e3 * d.low:+.1f},"
        f" {1e3 * d.high:+.1f}] mm over {EVAL} held-out episodes"
    )

# %%
fig, (left, right) = plt.subplots(1, 2, figsize=(11, 3.8))
best_score, mean_score = np.array(history).T
left.plot(best_score, "o-", label="best candidate")
left.plot(mean_score, "s-", label="mean of candidates")
left.set_xlabel("generation")
left.set_ylabel("mean training return")
left.legend()
right.boxplot([1e3 * v for v in results.values()], showfliers=False)
right.set_xticks(range(1, len(results) + 1), list(results))
right.set_ylabel("held-out RMS |e| [mm]")
fig.tight_layout()
plt.show()

# %% [markdown]
# Trained on the offset alone, even this tiny residual may beat UTPP and PP on seeds it never
# saw: the paired intervals printed above say whether it does, and by how much, at this small
# budget. Trained with the default steering-rate term (`rate_weight=0.01`) the residual buys a
# smoother command instead (see [the Gymnasium page](../gym.md)). The environment's reference:
# [Gymnasium environment](../api/envs.md).
