"""How far the PD actuators alone carry a clip: action 0 with the reference
policies' `action_offset = "reference"` makes the PD targets the reference
joints, so this rollout is what a tracking policy starts from. Runs one clip of
the shipped set from frame 0 with the randomisation at the model's nominal
values (sole friction 1, scene.xml), no payload, no pushes, with the actuator
stiffness scaled by each `--kp` factor (the damping by the matching `--kv` one),
and prints how long the robot stays up and its E_pos-l.

    python experiments/reference/pd_tracker.py --motion 0 --kp 1,2,4 --kv 1,1.4,1.6
"""

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.config import ConfigError, override
from ressafe_jax.envs.g1 import G1TrackingEnv
from ressafe_jax.evaluation import masked_mean, rollout
from ressafe_jax.motions import load_or_generate
from ressafe_jax.train_reference import REFERENCE_ENV, parse_list

NOMINAL = {"random_start": False, "randomization.friction_range": (1.0, 1.0),
           "randomization.mass_scale_range": (1.0, 1.0), "randomization.com_offset": 0.0,
           "randomization.strength_scale_range": (1.0, 1.0), "randomization.joint_offset": 0.0}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--motion", type=int, default=0)
    parser.add_argument("--kp", default="1,2,4", help="stiffness factors")
    parser.add_argument("--kv", default="1,1.4,1.6", help="damping factors, one per --kp")
    args = parser.parse_args()
    kps, kvs = parse_list(args.kp, "--kp", float), parse_list(args.kv, "--kv", float)
    if len(kps) != len(kvs):
        raise ConfigError(f"--kv: needs one factor per --kp ({len(kps)}), got {len(kvs)}")

    motions = load_or_generate("default", None, field="--dataset")
    if not 0 <= args.motion < motions.num_motions:
        raise ConfigError(f"--motion: {args.motion} not in [0, {motions.num_motions})")
    last = int(np.asarray(motions.length)[args.motion]) - 1
    for kp, kv in zip(kps, kvs):
        cfg = override(REFERENCE_ENV, {**NOMINAL, "randomization.kp_scale_range": (kp, kp),
                                       "randomization.kv_scale_range": (kv, kv)})
        env = G1TrackingEnv(motions, cfg, {"motion_id": float(args.motion),
                                           "payload_max_mass": 0.0, "push_vmax": 0.0})
        zero = jnp.zeros(env.action_size)
        traj = jax.jit(lambda key: rollout(env, lambda obs: zero, key, 1, last))(
            jax.random.PRNGKey(0))
        alive, error = traj["alive"], traj["e_pos_l_mm"]
        steps = int(alive.sum())
        end = "fell" if float((traj["fall"] * alive).max()) > 0 else "played the clip"
        print(f"kp x{kp:g}, kv x{kv:g}: {end} after {steps} of {last} steps, "
              f"E_pos-l {float(masked_mean(error, alive)[0]):.1f} mm (first 25 steps: "
              f"{float(masked_mean(error[:25], alive[:25])[0]):.1f})", flush=True)


if __name__ == "__main__":
    main()
