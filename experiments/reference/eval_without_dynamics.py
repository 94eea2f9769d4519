"""Does the dynamics randomisation make a tracking policy fall? Evaluates one
exported single-motion policy as `python -m ressafe_jax.evaluate` does (every
episode from frame 0, with and without payload), once with the policy's own
env config and once with `randomization.dynamics` off (nominal friction,
masses, CoM, gains, no joint offsets; payloads still per condition).

    python experiments/reference/eval_without_dynamics.py \\
        experiments/reference/gpu-a/policies/single-m0-baseline-s0 --episodes 16
"""

import argparse
import time
from pathlib import Path

import jax

from ressafe_jax import evaluate
from ressafe_jax.config import from_dict, override
from ressafe_jax.envs.g1 import G1EnvConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policy", type=Path)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    policy, meta, _ = evaluate.load_policy(args.policy)
    motions = evaluate.load_motions(args.policy, meta)
    own = from_dict(G1EnvConfig, meta["env_config"])
    params = jax.tree_util.tree_map(lambda x: x[None], policy)
    apply = evaluate.make_apply(meta)
    for name, cfg in (("as trained", own),
                      ("dynamics off", override(own, {"randomization.dynamics": False}))):
        t0 = time.perf_counter()
        res = evaluate.evaluate_policies(motions, cfg, apply, params, [0], args.episodes,
                                         jax.random.PRNGKey(args.seed), {"push_vmax": 0.0})[0]
        for cond in evaluate.CONDITIONS:
            r = res[cond]
            print(f"{name:12s} {cond:10s} E_pos-l {r['e_pos_l_mm_mean']:5.1f} ± "
                  f"{r['e_pos_l_mm_std']:4.1f} mm  falls {r['fall_rate_pct']:5.1f} %  "
                  f"steps {r['steps_mean']:5.0f}")
        print(f"{name:12s} {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
