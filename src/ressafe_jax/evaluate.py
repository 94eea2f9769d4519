"""`python -m ressafe_jax.evaluate`: tracking error and fall rate of G1 tracking policies.

    python -m ressafe_jax.evaluate experiments/reference/gpu-e/policies/single-m0-baseline-s0 \\
        experiments/reference/gpu-e/policies/single-m0-baseline_star-s0 --episodes 1000

Each argument is a policy folder written by `ressafe_jax.train_reference` (its
`checkpoints/<step>/` hold the inference parameters and the meta that rebuilds
the env: config, motions, traced params). Per policy and condition:

  payload     payloads U(0, --payload-max) kg (default 3) on the six arm links
  no_payload  none

with the policy's HuB-style dynamics randomisation (--dynamics trained, the
default) or the nominal robot (--dynamics nominal: friction, masses, CoM, gains
and joint set-points as in g1_mjcf; payloads still per condition), and pushes
of U(0, --push-vmax) m/s every 4 s (default 0: none), the same for every
policy. Every episode plays a motion from its first frame to its last (or to a
fall); a single-motion policy plays its motion, a general one plays episode i
on motion i mod M. Without payload, pushes or randomisation nothing is random,
so all episodes of that condition are one rollout. Reported:

  E_pos-l (mm)  per episode the mean over its steps of the mean body-position
                error in the robot's root frame (env metric e_pos_l_mm); then
                mean +- std over episodes (fallen ones included, up to the fall)
  fall rate (%) episodes that fell (or whose physics blew up)
  steps_mean    mean episode length in control steps (50 Hz): how far into the
                clip the policy gets (JSON only)

per motion and overall, as JSON (`results.json`) and a markdown table
(`results.md`) in --out, and, for policies evaluated on several motions, a
figure of both per motion (`per_motion.png`). All policies of one env
configuration run as one vmapped program.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.config import ConfigError, from_dict, override
from ressafe_jax.envs.g1 import G1EnvConfig, G1TrackingEnv
from ressafe_jax.evaluation import masked_mean, rollout
from ressafe_jax.motions.dataset import MotionSet

CONDITIONS = ("payload", "no_payload")


# --- core ------------------------------------------------------------------------------

def evaluate_policies(motions: MotionSet, env_config: G1EnvConfig, apply_fn, params,
                      motion_ids: list[int | None], num_episodes: int, key: jax.Array,
                      env_params: dict[str, float], payload_max: float = 3.0) -> list[dict]:
    """Evaluates P policies (params stacked on a leading axis, one `apply_fn`) under
    both conditions; returns one result dict per policy (see `summarize`).

    motion_ids[p]: the motion policy p plays (None: episode i plays motion i mod M).
    env_params: the env's traced params (push_vmax, ...); payload_max_mass is set
    per condition, safety_weight and motion_id do not matter here.
    """
    num_policies = len(motion_ids)
    cfg = override(env_config, {"random_start": False})
    M = motions.num_motions
    ids = np.stack([np.full(num_episodes, m) if m is not None else np.arange(num_episodes) % M
                    for m in motion_ids]).astype(np.int32)  # [P, E]
    horizon = int(np.max(np.asarray(motions.length)[np.unique(ids)])) - 1
    conds = {k: jnp.asarray(v, jnp.float32) for k, v in {**env_params, "safety_weight": 0.0,
                                                          "motion_id": -1.0}.items()}
    cond_params = {k: jnp.stack([v, v]) for k, v in conds.items()}
    cond_params["payload_max_mass"] = jnp.asarray([payload_max, 0.0], jnp.float32)

    def one(policy, motion_idx, p_env, k):
        env = G1TrackingEnv(motions, cfg, p_env)
        reset = lambda keys: jax.vmap(env.reset_to)(keys, motion_idx, jnp.zeros_like(motion_idx))
        record = lambda s: {"e_pos_l_mm": s.metrics["e_pos_l_mm"],
                            "fell": jnp.maximum(s.metrics["fall"], s.metrics["nan"]),
                            "payload_mass": s.metrics["payload_mass"]}
        traj = rollout(env, lambda obs: apply_fn(policy, obs), k, num_episodes, horizon,
                       record, reset=reset)
        alive = traj["alive"]
        return {"e_pos_l_mm": masked_mean(traj["e_pos_l_mm"], alive),
                "fell": (traj["fell"] * alive).max(0), "steps": alive.sum(0),
                "payload_mass": traj["initial"]["payload_mass"]}

    # vmap over conditions (inner) and policies (outer); same keys for every policy.
    over_conditions = jax.vmap(one, in_axes=(None, None, 0, None))
    run = jax.jit(jax.vmap(over_conditions, in_axes=(0, 0, None, None)))
    out = jax.device_get(run(params, jnp.asarray(ids), cond_params, key))
    results = []
    for p in range(num_policies):
        per = {c: {k: np.asarray(v[p, ci]) for k, v in out.items()}
               for ci, c in enumerate(CONDITIONS)}
        results.append({c: summarize(per[c], ids[p]) for c in CONDITIONS})
    return results


def summarize(episodes: dict, motion_ids: np.ndarray) -> dict:
    """Overall and per-motion E_pos-l (mean, std) and fall rate of one condition."""
    def stats(mask):
        e, f = episodes["e_pos_l_mm"][mask], episodes["fell"][mask]
        return {"episodes": int(mask.sum()), "e_pos_l_mm_mean": float(e.mean()),
                "e_pos_l_mm_std": float(e.std()), "fall_rate_pct": 100.0 * float(f.mean()),
                "steps_mean": float(episodes["steps"][mask].mean())}
    out = stats(np.ones_like(motion_ids, bool))
    out["payload_mass_mean_kg"] = float(np.mean(episodes["payload_mass"]))
    out["per_motion"] = {int(m): stats(motion_ids == m) for m in np.unique(motion_ids)}
    return out


def markdown_table(rows: list[tuple[str, dict]]) -> str:
    """Table 1/2 layout: E_pos-l with/without payload, fall rate with/without."""
    lines = ["| policy | E_pos-l w. payload (mm) | E_pos-l w/o payload (mm) "
             "| fall rate w. payload (%) | fall rate w/o payload (%) | episodes |",
             "| --- | --- | --- | --- | --- | --- |"]
    for name, r in rows:
        p, n = r["payload"], r["no_payload"]
        lines.append(f"| {name} | {p['e_pos_l_mm_mean']:.1f} ± {p['e_pos_l_mm_std']:.1f} "
                     f"| {n['e_pos_l_mm_mean']:.1f} ± {n['e_pos_l_mm_std']:.1f} "
                     f"| {p['fall_rate_pct']:.2f} | {n['fall_rate_pct']:.2f} "
                     f"| {p['episodes']} + {n['episodes']} |")
    return "\n".join(lines) + "\n"


# --- loading policies ------------------------------------------------------------------

def load_motions(policy_dir: Path, meta: dict) -> MotionSet:
    """The motions a policy was trained on: its own clip (single-motion policies
    keep motion.npz), the shipped default set, or its dataset file, regenerated
    from its recipe (num, seed) when missing."""
    from ressafe_jax.motions import load, load_or_generate

    own = policy_dir / "motion.npz"
    if own.exists():
        return load(own)
    data = meta.get("dataset")
    if not data:
        raise ConfigError(f"{policy_dir}: meta has no 'dataset' entry")
    return load_or_generate(data["path"], data.get("generate"), field="dataset.path")


def load_policy(policy_dir: Path, step: int | None = None):
    """(policy params, meta, step) of a policy folder; errors name the path."""
    from ressafe_jax.ppo import checkpoint

    policy, meta, step = checkpoint.restore_policy(policy_dir, step)
    if meta.get("kind") != "g1-reference":
        raise ConfigError(f"{policy_dir}: not a G1 tracking policy (meta kind "
                          f"{meta.get('kind')!r})")
    return policy, meta, step


def load_rollout_env(policy_dir: Path, payload_max: float = 0.0):
    """For scripted rollouts of one exported single-motion policy (the scripts in
    experiments/reference): (env, act, motions), with `act(obs) -> action` the
    deterministic policy and the env of its config playing its clip from
    `reset_to(key, 0, 0)`, payloads U(0, payload_max) kg, pushes off."""
    params, meta, _ = load_policy(policy_dir)
    motions = load_motions(policy_dir, meta)
    cfg = override(from_dict(G1EnvConfig, meta["env_config"]), {"random_start": False})
    env = G1TrackingEnv(motions, cfg, {"motion_id": 0.0, "payload_max_mass": payload_max,
                                       "push_vmax": 0.0})
    apply = make_apply(meta)
    return env, (lambda obs: apply(params, obs)), motions


def make_apply(meta: dict):
    from ressafe_jax.ppo.config import PPOConfig
    from ressafe_jax.ppo.networks import ActorCritic, make_inference_fn

    ppo = from_dict(PPOConfig, meta["ppo"])
    net = ActorCritic({k: tuple(v) for k, v in meta["obs_size"].items()}, meta["action_size"],
                      ppo.hidden_sizes, ppo.activation, ppo.init_std)
    low = jnp.asarray(meta["action_low"], jnp.float32)
    high = jnp.asarray(meta["action_high"], jnp.float32)
    inference = make_inference_fn(net, ppo.normalize_obs, low, high)
    return lambda params, obs: inference(params, obs, None)


DYNAMICS = ("trained", "nominal")


def evaluate_dirs(policy_dirs: list[Path], num_episodes: int, seed: int = 0,
                  push_vmax: float = 0.0, payload_max: float = 3.0,
                  step: int | None = None, dynamics: str = "trained") -> list[dict]:
    """Evaluates policy folders, grouping those that share env config, motions and
    network shape into one vmapped run. Returns one row per folder.
    dynamics: "trained" (each policy's own dynamics randomisation) or "nominal"
    (randomization.dynamics off)."""
    if dynamics not in DYNAMICS:
        raise ConfigError(f"--dynamics: expected one of {', '.join(DYNAMICS)}, got {dynamics!r}")
    loaded = []
    for d in policy_dirs:
        policy, meta, s = load_policy(d, step)
        loaded.append((d, policy, meta, s))
    groups: dict[str, list] = {}
    for item in loaded:
        d, _, meta, _ = item
        own = (d / "motion.npz").exists()  # single-motion policies: their clip
        sig = json.dumps([meta["env_config"], meta["ppo"]["hidden_sizes"], meta["obs_size"],
                          meta["dataset"], meta["motion_id"] if own else None], sort_keys=True)
        groups.setdefault(sig, []).append(item)
    rows = {}
    for items in groups.values():
        d0, _, meta0, _ = items[0]
        motions = load_motions(d0, meta0)
        env_config = from_dict(G1EnvConfig, meta0["env_config"])
        if dynamics == "nominal":
            env_config = override(env_config, {"randomization.dynamics": False})
        own = (d0 / "motion.npz").exists()
        ids = [0 if own else (None if it[2]["motion_id"] < 0 else int(it[2]["motion_id"]))
               for it in items]
        group = _evaluate_group(items, ids, motions, env_config, num_episodes, seed,
                                push_vmax, payload_max)
        rows.update({d: {**row, "dynamics": dynamics} for d, row in group.items()})
    return [rows[str(d)] for d in policy_dirs]


def _evaluate_group(items, ids, motions, env_config, num_episodes, seed, push_vmax,
                    payload_max) -> dict:
    params = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[it[1] for it in items])
    apply_fn = make_apply(items[0][2])
    t0 = time.perf_counter()
    results = evaluate_policies(motions, env_config, apply_fn, params, ids, num_episodes,
                                jax.random.PRNGKey(seed), {"push_vmax": push_vmax}, payload_max)
    seconds = time.perf_counter() - t0
    out = {}
    for (d, _, meta, step), motion_id, res in zip(items, ids, results):
        out[str(d)] = {"policy": str(d), "label": meta.get("label", Path(d).name),
                       "step": step, "env_steps": meta.get("env_steps"),
                       "push_vmax": push_vmax, "payload_max_kg": payload_max,
                       "motion_id": motion_id, "eval_seconds": seconds, **res}
    return out


# --- CLI -------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.evaluate",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("policies", nargs="+", type=Path, help="policy folders")
    parser.add_argument("--episodes", type=int, default=1000, help="episodes per condition")
    parser.add_argument("--step", type=int, default=None, help="checkpoint step (default latest)")
    parser.add_argument("--push-vmax", type=float, default=0.0,
                        help="pushes: kick speed U(0, v) m/s every 4 s (default 0: none)")
    parser.add_argument("--payload-max", type=float, default=3.0, help="kg per payload link")
    parser.add_argument("--dynamics", default="trained", choices=DYNAMICS,
                        help="trained: the policy's dynamics randomisation; nominal: none")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for results.json and results.md (default: print only)")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    if args.episodes <= 0:
        raise ConfigError(f"--episodes: must be positive, got {args.episodes}")
    if args.push_vmax < 0:
        raise ConfigError(f"--push-vmax: must be >= 0, got {args.push_vmax}")
    if args.payload_max < 0:
        raise ConfigError(f"--payload-max: must be >= 0, got {args.payload_max}")
    if args.out is not None and (args.out / "results.json").exists() and not args.overwrite:
        raise FileExistsError(f"--out: {args.out}/results.json exists; pass --overwrite "
                              "or choose another folder")
    device = jax.devices()[0]
    print(f"[evaluate] {len(args.policies)} policies x {len(CONDITIONS)} conditions x "
          f"{args.episodes} episodes, {args.dynamics} dynamics, on "
          f"{device.platform}:{device.device_kind}", flush=True)
    rows = evaluate_dirs(args.policies, args.episodes, args.seed, args.push_vmax,
                         args.payload_max, args.step, args.dynamics)
    table = markdown_table([(r["label"], r) for r in rows])
    print(table)
    if args.out is not None:
        from ressafe_jax.experiment import write_json
        write_json(args.out / "results.json",
                   {"rows": rows, "device": f"{device.platform}:{device.device_kind}",
                    "episodes": args.episodes, "seed": args.seed,
                    "dynamics": args.dynamics, "push_vmax": args.push_vmax})
        (args.out / "results.md").write_text(table)
        print(f"[evaluate] wrote {args.out}/results.json, results.md")
        try:
            from ressafe_jax.plots import per_motion_figure
            if per_motion_figure(rows, args.out / "per_motion.png"):
                print(f"[evaluate] wrote {args.out}/per_motion.png")
        except Exception as err:  # a plot must never lose the results written above
            print(f"[evaluate] per_motion.png not written: {err}")
    return rows


if __name__ == "__main__":
    from ressafe_jax.ppo.checkpoint import CheckpointError
    try:
        main()
    except (ConfigError, FileNotFoundError, FileExistsError, CheckpointError) as err:
        sys.exit(f"error: {err}")
