"""The probe behind the reading of g1-dh's result (experiments/RESULTS.md, Table 1): what a
"box" hyperplane must exclude of U to move a_ref at all, and what the coverage term charges
for it, along the committed Baseline's own episodes (payloads U(0, 3) kg, motion 0).

For every a_ref visited (48 envs x 100 steps, a plane that allows all) and random unit
directions a, it reports the policy's b in [0, 1] at which the plane's boundary reaches
a_ref (any smaller b leaves a_ref untouched), and the per-step coverage price
(coverage_weight * mean squared correction of the filter's virtual inputs over U) of the
plane that moves a_ref by 0.1 and by 0.5 action units along a, beside the alive bonus.

    python scripts/probe_dh_plane_cost.py     # ~2 min on a 2-core CPU
"""

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.envs.wrappers import wrap_for_training
from ressafe_jax.tasks import g1_filter as T

NUM_ENVS, STEPS, DIRECTIONS = 48, 100, 64


def visited_references(env, key):
    allow_all = jnp.zeros((NUM_ENVS, env.action_size)).at[:, -1].set(-1.0)  # b <= 0

    def step(state, _):
        state = env.step(state, allow_all)
        return state, state.info["a_ref"]

    _, a_ref = jax.lax.scan(step, env.reset(jax.random.split(key, NUM_ENVS)), None, STEPS)
    return a_ref.reshape(-1, a_ref.shape[-1])


def plane_costs(dh, a_ref, a):
    """(b at which the boundary reaches a_ref, coverage price at moves 0.1 and 0.5)."""
    lo, hi = dh.box_range(a)
    level = (a @ a_ref - lo) / (hi - lo)
    price = [dh.params["coverage_weight"] * dh.excluded(a, a @ a_ref + d * jnp.linalg.norm(a))
             for d in (0.1, 0.5)]
    return level, *price


def main():
    setup = T.filter_setup([T.DEFAULT_REFERENCE], [])
    params = {"env": {"payload_max_mass": 3.0, "motion_id": 0.0},
              "filter": {**T.DH_WEIGHTS, "random_input_prob": 0.0},
              "curriculum": {"push_vmax": 0.0}}
    dh = T.make_filter("dh", setup, params, "safety")
    env = wrap_for_training(dh, episode_length=T.EPISODE_LENGTH)
    a_ref = jax.jit(lambda k: visited_references(env, k))(jax.random.PRNGKey(0))
    key_a, key_i = jax.random.split(jax.random.PRNGKey(1))
    a = jax.random.normal(key_a, (DIRECTIONS, a_ref.shape[-1]))
    a = a / jnp.linalg.norm(a, axis=-1, keepdims=True)
    refs = a_ref[jax.random.choice(key_i, a_ref.shape[0], (DIRECTIONS,))]
    level, p01, p05 = map(np.asarray, jax.jit(jax.vmap(lambda r, d: plane_costs(dh, r, d)))(
        refs, a))
    print(f"U: half-widths {np.asarray(dh.base_high - dh.base_low).min() / 2:.2f}-"
          f"{np.asarray(dh.base_high - dh.base_low).max() / 2:.2f} action units; "
          f"|a_ref| along the episodes: median {np.median(np.linalg.norm(a_ref, axis=-1)):.2f}")
    print(f"b at which the boundary reaches a_ref: median {np.median(level):.3f}, "
          f"5-95 % {np.percentile(level, 5):.3f}-{np.percentile(level, 95):.3f}")
    print(f"coverage price per step of moving a_ref by 0.1 / 0.5: median {np.median(p01):.2f}"
          f" / {np.median(p05):.2f} (alive bonus {T.DH_WEIGHTS['alive_bonus']})")


if __name__ == "__main__":
    main()
