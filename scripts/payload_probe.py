"""Can a residual's observation tell a loaded robot from an unloaded one, and how soon?
The lever 'what the residual observes' (issue 50) only helps where the actor's input
does not already carry the payload. A probe, no training: the reference alone (a zero
residual) plays `episodes` full clips from frame 0 with payload (U(0, PAYLOAD) kg per arm
link) and as many without, in the env of a filter export (`like`: its env overrides);
per window of control steps, a ridge regression from the actor's observation at a step
to the episode's total payload mass, fit on 3/4 of the episodes and scored (R^2, and the
share of held-out steps whose loaded/unloaded call is right) on the rest, for

  safety   the paper's actor input, proprioception and a_ref (122 dims)
  history  the same and the last step's proprioception (215, --actor-obs history)

    python scripts/payload_probe.py experiments/ressafe/calm-pull-gpu-53M/pull0.3-s0 \\
        experiments/reference/baseline-m0 --episodes 64 --steps 100

Only steps before an episode's first fall count. CPU: about 6 minutes at these sizes.
"""
from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.policies import load_policy
from ressafe_jax.tasks.g1_filter import EVAL_SEED, export_filter_env
from ressafe_jax.workflows.evaluate import FILTER_KINDS
from ressafe_jax.workflows.render import env_params

PROPRIO = 93  # the G1's obs["safety_actor"]: one step's proprioception
WINDOWS = ((0, 5), (5, 25), (25, 50), (50, 100))  # control steps (50 Hz)
LOADED_KG = 0.5  # a total payload above this counts as loaded in the hit rate


def rollouts(like: str, reference: str, episodes: int, steps: int, payload: float,
             seed: int):
    """The actor's history observation [E, T, 215], alive [E, T] (before the first
    done) and the total payload mass [E] of `episodes` reference-alone episodes."""
    _, meta, _, _ = load_policy(like, FILTER_KINDS)
    env, _ = export_filter_env(meta["task_meta"], [reference], env_params(payload), "history")
    zero = jnp.zeros(env.action_size)

    def one(key):
        state0 = env.reset_to(key, ref_index=jnp.int32(0), motion=jnp.int32(0),
                              frame=jnp.int32(0))

        def body(state, _):
            nxt = env.step(state, zero)
            return nxt, {"obs": state.obs["actor"], "done": nxt.done}

        traj = jax.lax.scan(body, state0, None, length=steps)[1]
        return traj, state0.metrics["payload_mass"]

    keys = jax.random.split(jax.random.PRNGKey(seed), episodes)
    traj, mass = jax.device_get(jax.jit(jax.vmap(one))(keys))
    alive = np.cumsum(traj["done"], axis=1) == 0
    alive = np.concatenate([np.ones_like(alive[:, :1]), alive[:, :-1]], axis=1)
    return np.asarray(traj["obs"]), alive, np.asarray(mass)


def features(obs: np.ndarray, which: str) -> np.ndarray:
    """The actor input `which` names, from the history observation [..., 215]."""
    if which == "history":
        return obs
    return np.concatenate([obs[..., :PROPRIO], obs[..., 2 * PROPRIO:]], axis=-1)


def ridge_score(x_train, y_train, x_test, y_test, alpha: float = 1.0) -> dict:
    """R^2 and loaded/unloaded hit rate of a ridge regression (standardised inputs)."""
    mean, std = x_train.mean(0), x_train.std(0) + 1e-6
    a, b = (x_train - mean) / std, (x_test - mean) / std
    a, b = np.c_[a, np.ones(len(a))], np.c_[b, np.ones(len(b))]
    w = np.linalg.solve(a.T @ a + alpha * np.eye(a.shape[1]), a.T @ y_train)
    pred = b @ w
    r2 = 1.0 - np.sum((pred - y_test) ** 2) / np.sum((y_test - y_test.mean()) ** 2)
    hits = np.mean((pred > LOADED_KG) == (y_test > LOADED_KG))
    return {"r2": float(r2), "hit_rate": float(hits), "steps": int(len(y_test))}


def probe(obs, alive, mass, which: str, window, test_share: float = 0.25,
          seed: int = 0) -> dict:
    """`ridge_score` of the steps of `window` in the alive part of each episode, the
    episodes split into train and test (not the steps: one episode's steps are alike)."""
    t0, t1 = window
    order = np.random.default_rng(seed).permutation(len(mass))
    test = np.zeros(len(mass), bool)
    test[order[:max(1, int(test_share * len(mass)))]] = True
    x = features(obs[:, t0:t1], which)
    keep = alive[:, t0:t1]
    y = np.broadcast_to(mass[:, None], keep.shape)
    pick = lambda m: (x[keep & m[:, None]], y[keep & m[:, None]])
    return ridge_score(*pick(~test), *pick(test))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("like", help="a filter export whose env the probe plays")
    parser.add_argument("reference")
    parser.add_argument("--episodes", type=int, default=64, help="per condition")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--payload", type=float, default=3.0, help="kg per arm link, max")
    parser.add_argument("--out", default=None, help="a JSON file for the scores")
    args = parser.parse_args()
    parts = [rollouts(args.like, args.reference, args.episodes, args.steps, p, EVAL_SEED + i)
             for i, p in enumerate((args.payload, 0.0))]
    obs, alive, mass = (np.concatenate(x) for x in zip(*parts))
    scores = {which: {f"steps_{t0}_{t1}": probe(obs, alive, mass, which, (t0, t1))
                      for t0, t1 in WINDOWS if t1 <= args.steps}
              for which in ("safety", "history")}
    for which, by_window in scores.items():
        print(which, {w: (round(s["r2"], 3), round(s["hit_rate"], 3))
                      for w, s in by_window.items()})
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"args": vars(args), "mean_loaded_mass_kg": float(mass[mass > 0].mean()),
                       "scores": scores}, f, indent=1)


if __name__ == "__main__":
    main()
