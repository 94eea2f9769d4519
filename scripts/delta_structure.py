"""What a residual filter's correction is made of: Delta = a_applied - u per step, loaded
(U(0, 3) kg per arm link) and unloaded, on the first `steps` control steps of `episodes`
full-clip episodes from frame 0 (pushes off), until each episode's first done.

    python scripts/delta_structure.py experiments/ressafe/residual-gpu-53M \\
        experiments/reference/baseline-m0 --episodes 16 --steps 400

Prints per condition: mean ||Delta||, the share of E||Delta||^2 that the mean Delta
vector holds (a standing offset would hold all of it), Delta's lag-k autocorrelation,
its per-step change against a_ref's, how much of its variance a regression on a_ref's
deviation from its mean explains (a damping of the motion would explain it), and mean
||Delta|| in windows of the episode (WINDOWS, in control steps: how soon a correction
starts); then the cosine between the two conditions' mean Delta. CPU: about 2.5 minutes.
"""
from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.policies import load_policy, policy_fn
from ressafe_jax.tasks.g1_filter import EVAL_SEED, export_filter_env
from ressafe_jax.workflows.evaluate import FILTER_KINDS
from ressafe_jax.workflows.render import env_params


def rollouts(filter_dir: str, reference: str, episodes: int, steps: int, payload: float):
    """Delta [E, T, A], a_ref [E, T, A] and alive [E, T] (before the first done)."""
    params, meta, _, _ = load_policy(filter_dir, FILTER_KINDS)
    env, _ = export_filter_env(meta["task_meta"], [reference], env_params(payload))
    act = policy_fn(meta)

    def one(key):
        state0 = env.reset_to(key, ref_index=jnp.int32(0), motion=jnp.int32(0),
                              frame=jnp.int32(0))

        def body(state, _):
            nxt = env.step(state, act(params, state.obs))
            return nxt, {"delta": nxt.info["last_applied"] - nxt.info["u"],
                         "u": nxt.info["u"], "done": nxt.done}

        return jax.lax.scan(body, state0, None, length=steps)[1]

    keys = jax.random.split(jax.random.PRNGKey(EVAL_SEED), episodes)
    traj = jax.device_get(jax.jit(jax.vmap(one))(keys))
    alive = np.cumsum(traj["done"], axis=1) == 0
    return np.asarray(traj["delta"]), np.asarray(traj["u"]), alive


def autocorrelation(delta, alive, lag: int) -> float:
    centred = delta - delta[alive].mean(0)
    both = (alive[:, lag:] & alive[:, :-lag])[..., None]
    return float((centred[:, lag:] * centred[:, :-lag] * both).sum()
                 / (centred ** 2 * alive[..., None]).sum())


WINDOWS = ((0, 25), (25, 50), (50, 100), (100, 200), (200, 400))  # control steps (50 Hz)


def norm_by_window(delta, alive) -> dict:
    """Mean ||Delta|| over the alive steps of each window [t0, t1) of WINDOWS."""
    norms = np.linalg.norm(delta, axis=2)
    return {f"delta_norm_steps_{t0}_{t1}": float(norms[:, t0:t1][alive[:, t0:t1]].mean())
            for t0, t1 in WINDOWS if alive[:, t0:t1].any()}


def describe(delta, u, alive) -> dict:
    d, a_ref = delta[alive], u[alive]
    mean = d.mean(0)
    dc, uc = d - mean, a_ref - a_ref.mean(0)
    slope = (dc * uc).sum() / (uc * uc).sum()
    step = lambda x: np.linalg.norm(np.diff(x, axis=1), axis=2)[alive[:, 1:]].mean()
    return {"steps": int(alive.sum()), "mean_delta_norm": np.linalg.norm(d, axis=1).mean(),
            "offset_share": np.sum(mean ** 2) / (d ** 2).sum(1).mean(),
            **{f"autocorr_lag{k}": autocorrelation(delta, alive, k) for k in (1, 5, 25)},
            "delta_step_change": step(delta), "a_ref_step_change": step(u),
            "damping_r2": 1 - ((dc - slope * uc) ** 2).sum() / (dc ** 2).sum(),
            **norm_by_window(delta, alive), "mean_delta": mean}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("filter_dir")
    parser.add_argument("reference")
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--steps", type=int, default=400)
    args = parser.parse_args()
    stats = {}
    for name, payload in (("payload", 3.0), ("no_payload", 0.0)):
        stats[name] = describe(*rollouts(args.filter_dir, args.reference, args.episodes,
                                         args.steps, payload))
        print(name, {k: (round(float(v), 3) if k != "steps" else v)
                     for k, v in stats[name].items() if k != "mean_delta"})
    m1, m0 = stats["payload"]["mean_delta"], stats["no_payload"]["mean_delta"]
    print(f"cosine of the two mean Delta vectors: "
          f"{m1 @ m0 / np.linalg.norm(m1) / np.linalg.norm(m0):.3f}")


if __name__ == "__main__":
    main()
