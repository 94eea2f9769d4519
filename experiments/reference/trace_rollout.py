"""Where a tracking policy falls: deterministic rollouts of one exported
single-motion policy from frame 0, printing every `--every` frames the local
tracking error, the anchor (pelvis) and CoM offsets to the reference, the feet
in contact and, at the end, which fall test fired. A few seeds show where and how
a policy falls, not how often: take rates from `python -m ressafe_jax.evaluate`
(run 3's Baseline played the clip in 1 of 3 traces but in 0 of 16 evaluation
episodes).

    python experiments/reference/trace_rollout.py \\
        experiments/reference/gpu-f/policies/single-m0-baseline-s0 --seeds 0,1,2
"""

import argparse
from pathlib import Path

import jax
import numpy as np

from ressafe_jax import evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policy", type=Path)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--payload", type=float, default=0.0, help="max payload kg per link")
    parser.add_argument("--every", type=int, default=25)
    args = parser.parse_args()

    env, act, motions = evaluate.load_rollout_env(args.policy, args.payload)
    step = jax.jit(lambda s: env.step(s, act(s.obs)))
    last = int(motions.length[0]) - 1
    for seed in (int(x) for x in args.seeds.split(",")):
        s = env.reset_to(jax.random.PRNGKey(seed), 0, 0)
        while True:
            s = step(s)
            frame, done = int(s.info["frame"]), bool(s.done > 0)
            if frame % args.every == 0 or done:
                tr = jax.device_get(s.info["tracking"])
                anchor = tr["body_pos"][0] - tr["ref_body_pos"][0]
                com = tr["com"][:2] - tr["ref_com"][:2]
                print(f"seed {seed} frame {frame:3d}  E_pos-l {float(s.metrics['e_pos_l_mm']):5.1f} mm"
                      f"  anchor {np.round(anchor, 3)}  CoM-ref xy {np.round(com, 3)}"
                      f"  feet {tr['foot_contact'].astype(int)}")
            if done:
                fired = [k[5:] for k, v in s.metrics.items() if k.startswith("fall_") and v > 0]
                end = f"fell ({', '.join(fired)})" if fired else "played the clip"
                print(f"seed {seed}: {end} at frame {frame} of {last}")
                break


if __name__ == "__main__":
    main()
