"""The probe behind g1-dh's share of uniform training inputs (tasks/g1_filter.py):
the mean episode length of the G1 around the committed Baseline, payloads U(0, 3) kg,
under a DH plane that allows all of U, for several shares of uniform inputs.

    python scripts/probe_dh_input_share.py     # ~1.5 min on a 2-core CPU
"""

import jax
import jax.numpy as jnp

from ressafe_jax.envs.wrappers import wrap_for_training
from ressafe_jax.tasks import g1_filter as T

NUM_ENVS, STEPS = 48, 250
SHARES = (0.0, 0.01, 0.03, 0.1)


def episode_ends(setup, share, key):
    params = {"env": {"payload_max_mass": 3.0, "motion_id": 0.0},
              "filter": {**T.DH_WEIGHTS, "random_input_prob": share},
              "curriculum": {"push_vmax": 0.0}}
    env = wrap_for_training(T.make_filter("dh", setup, params, "safety"),
                            episode_length=T.EPISODE_LENGTH)
    allow_all = jnp.zeros((NUM_ENVS, env.action_size)).at[:, -1].set(-1.0)  # b <= 0

    def step(state, _):
        state = env.step(state, allow_all)
        return state, state.done

    _, dones = jax.lax.scan(step, env.reset(jax.random.split(key, NUM_ENVS)), None, STEPS)
    return dones.sum()


def main():
    setup = T.filter_setup([T.DEFAULT_REFERENCE], [])
    ends = jax.jit(lambda share, key: episode_ends(setup, share, key))
    for share in SHARES:
        n = float(ends(jnp.float32(share), jax.random.PRNGKey(0)))
        print(f"uniform inputs on {share:.0%} of the steps: {n:.0f} episode ends in "
              f"{NUM_ENVS * STEPS} env steps, mean length ~{NUM_ENVS * STEPS / max(n, 1):.0f}")


if __name__ == "__main__":
    main()
