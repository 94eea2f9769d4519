"""Which dynamics draws make a tracking policy fall, when and by which test?
Rolls one exported single-motion policy out from frame 0 (as `python -m
ressafe_jax.evaluate` does, pushes off, payload U(0, --payload) kg), prints the
steps its falls came at and the fall tests that fired, and, per randomised
quantity, the fall rate in the lower, middle and upper third of its draws and
the correlation of the draw with falling.

    python experiments/reference/falls_by_dynamics.py \\
        experiments/reference/gpu-f/policies/single-m0-baseline-s0 --episodes 128
"""

import argparse
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax import evaluate
from ressafe_jax.envs.g1 import G1TrackingEnv
from ressafe_jax.envs.g1 import constants as C
from ressafe_jax.envs.g1 import randomize as R
from ressafe_jax.evaluation import rollout

LEGS = np.arange(len(C.LEG_JOINTS))  # actuators are in joint order
FALL_TESTS = ("fall", "fall_anchor", "fall_tilt", "fall_height", "fall_contact")


def draws(env: G1TrackingEnv, nominal: dict, rand: dict) -> dict[str, jax.Array]:
    """One env's randomised quantities as scalars (ratios to the nominal model)."""
    sys_, model = env.system, rand["model"]
    com_ids = jnp.asarray(sys_.com_body_ids)
    com = model["body_ipos"][com_ids] - nominal["body_ipos"][com_ids]
    kp, strength = model["kp"] / nominal["kp"], model["force_limit"] / nominal["force_limit"]
    return {
        "friction": model["pair_friction"][sys_.foot_pair_ids[0], 0],
        "mass_total_ratio": model["body_mass"].sum() / nominal["body_mass"].sum(),
        "kp_ratio_mean": jnp.mean(kp),
        "kp_ratio_legs": jnp.mean(kp[LEGS]),
        "kv_ratio_mean": jnp.mean(model["kv"] / nominal["kv"]),
        "strength_ratio_min": jnp.min(strength),
        "strength_ratio_legs": jnp.mean(strength[LEGS]),
        "com_shift_x_mm": 1e3 * com[:, 0].mean(),
        "com_shift_y_mm": 1e3 * com[:, 1].mean(),
        "joint_offset_abs_mean": jnp.mean(jnp.abs(rand["joint_offset"])),
        "payload_kg": rand["payload_mass"].sum(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policy", type=Path)
    parser.add_argument("--episodes", type=int, default=128)
    parser.add_argument("--payload", type=float, default=0.0, help="max payload kg per link")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env, act, motions = evaluate.load_rollout_env(args.policy, args.payload)
    horizon = int(motions.length[0]) - 1
    zeros = jnp.zeros(args.episodes, jnp.int32)
    reset = lambda keys: jax.vmap(env.reset_to)(keys, zeros, zeros)
    nominal = R.nominal_fields(env.system)
    record = lambda s: {n: s.metrics[n] for n in FALL_TESTS}

    @jax.jit
    def run(key):
        # One reset: the rollout starts from these states, and the draws (fixed per
        # episode) are read from them.
        initial = reset(jax.random.split(key, args.episodes))
        traj = rollout(env, act, key, args.episodes, horizon, record, reset=lambda _: initial)
        return traj, jax.vmap(lambda r: draws(env, nominal, r))(initial.info["randomization"])

    t0 = time.perf_counter()
    traj, sampled = jax.device_get(run(jax.random.PRNGKey(args.seed)))
    alive = np.asarray(traj["alive"])
    fell = (np.asarray(traj["fall"]) * alive).max(0) > 0
    print(f"{args.episodes} episodes, payload U(0, {args.payload}) kg per link: "
          f"{100 * fell.mean():.1f} % falls ({time.perf_counter() - t0:.0f} s)")
    if fell.any():
        # The step each fall ended its episode at, and the tests that fired then.
        end = alive.sum(0).astype(int) - 1
        frames = end[fell] + 1
        fired = {k[5:]: int((traj[k][end[fell], np.flatnonzero(fell)] > 0).sum())
                 for k in FALL_TESTS[1:]}
        print(f"fall steps: min {frames.min()}, median {int(np.median(frames))}, "
              f"max {frames.max()}; tests fired (a fall can fire several): "
              + ", ".join(f"{k} {v}" for k, v in fired.items()))
    print(f"{'quantity':24s} {'range':>17s}   falls by third (low / mid / high)   corr")
    for name, values in sampled.items():
        x = np.asarray(values)
        if np.ptp(x) == 0:
            continue
        edges = np.quantile(x, [1 / 3, 2 / 3])
        bins = np.digitize(x, edges)
        rates = [100 * fell[bins == b].mean() if (bins == b).any() else float("nan")
                 for b in range(3)]
        corr = np.corrcoef(x, fell)[0, 1] if 0 < fell.mean() < 1 else float("nan")
        print(f"{name:24s} {x.min():8.3f}..{x.max():8.3f}   "
              f"{rates[0]:5.1f} / {rates[1]:5.1f} / {rates[2]:5.1f} %"
              f"{'':14s}{corr:+.2f}")


if __name__ == "__main__":
    main()
