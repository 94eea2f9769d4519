"""`python -m ressafe_jax.train_reference`: the G1 tracking (reference) policies.

Trains the paper's pi_ref and its baselines with the project's PPO, all
variants x seeds as one vmapped program (one compile), then evaluates them
(`ressafe_jax.evaluate`) and exports inference checkpoints:

  baseline       no payload randomisation                 (params: payload_max_mass 0)
  baseline_star  payloads U(0, 3) kg on the six arm links (payload_max_mass 3)
  safety50       baseline_star + the safety cost, w = 50  (safety_weight 50)
  safety100      baseline_star + the safety cost, w = 100 (safety_weight 100)

(the safety cost: envs.g1.config.RewardConfig). Families:

  single   trained and evaluated on one motion (--motion K of the dataset; the
           paper's Tables 1-2); the export keeps that clip as motion.npz
  general  trained on the whole dataset (the generalisation and hardware parts)
  both     single and general members in the same program

    python -m ressafe_jax.train_reference                      # small CPU default
    python -m ressafe_jax.train_reference --preset gpu --family both \\
        --variants all --seeds 0 --general-seeds 0,1,2,3 --stages 2 \\
        --dataset experiments/data/motions_1024.npz --generate 1024

Writes experiments/reference/<run>/: policies/<label>/checkpoints/<env step
chunk>/ (inference-only, about 1 MB, one per --stages), policies/<label>/learner/
(the final networks, observation statistics and learning rate, 3 MB: what
--init-from warm-starts from), train/ (full resumable training state and
metrics.jsonl), results.json and results.md (evaluation),
training.png, config.json. Labels: single-m<K>-<variant>-s<seed>,
general-<variant>-s<seed>.

Longer training than one run allows (e.g. one GPU call): --init-from RUN_DIR
starts every member from the learner export of the member with the same label
in RUN_DIR (or, with --init-variant V, of the same family, motion and seed with
variant V: e.g. the safety variants fine-tuned from Baseline*; --init-variant
safety50=baseline_star,safety100=baseline_star maps only the variants it names,
the others keep their own, so one run can continue Baseline and start the
safety variants from Baseline*; with --init-motion
K, single-motion members start from motion K's learner: a policy of one clip
warm-starting another; with --init-label 'general-*=single-m0-baseline-s0',
the members whose label matches the pattern start from that one learner, e.g.
the general policies from a single-motion one), and takes its push v_max; env
steps then count on from the source's (meta "total_env_steps").
--time-limit S ends training after the chunk that ends S seconds in (exported
as the final stage), so that a run fits a budget.

Overrides: env.<G1EnvConfig field>=v, ppo.<PPOConfig field>=v.
"""

from __future__ import annotations

import argparse
import dataclasses
import fnmatch
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.config import ConfigError, override, to_dict
from ressafe_jax.envs.g1 import (G1EnvConfig, G1TrackingEnv, PushConfig, StartConfig,
                                 default_params)
from ressafe_jax.envs.g1 import randomize as R
from ressafe_jax.envs.g1 import start
from ressafe_jax.experiment import choose_run_dir, write_json
from ressafe_jax.motions.dataset import save as save_motions
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.runner import Runner, stack_hparams, steps_per_second
from ressafe_jax.ppo.train import default_hparams, make_ppo, warm_start

VARIANTS = {
    "baseline": {"payload_max_mass": 0.0, "safety_weight": 0.0},
    "baseline_star": {"payload_max_mass": 3.0, "safety_weight": 0.0},
    "safety50": {"payload_max_mass": 3.0, "safety_weight": 50.0},
    "safety100": {"payload_max_mass": 3.0, "safety_weight": 100.0},
}

# The env of the reference policies: actions offset from the reference motion, the
# push curriculum on the fall rate (their episodes end with the clip) and start
# frames weighted towards the phases where training falls (StartConfig; runs gpu-b
# and gpu-c of experiments/RESULTS.md used it).
REFERENCE_ENV = G1EnvConfig(action_offset="reference",
                            push=PushConfig(curriculum="fall_rate"),
                            start=StartConfig(sampling="failures"))

# Sizes per preset; the PPO hyperparameters are rsl_rl/BeyondMimic's for tracking
# (the paper's Table 6 is the residual's).
_PPO = dict(rollout_length=24, num_minibatches=4, num_epochs=5, learning_rate=1e-3,
            lr_schedule="adaptive", desired_kl=0.01, entropy_coef=0.005, init_std=0.3,
            max_grad_norm=1.0, gamma=0.99, gae_lambda=0.95)
PRESETS = {
    # members x num_envs envs in all; total_env_steps is per member
    "cpu": {"num_envs": 32, "total_env_steps": 30_720, "updates_per_chunk": 5,
            "eval_episodes": 32, "stages": 2},
    # 1024 envs per member: more PPO updates per sample. On one H100, Baseline at
    # 7.1 M steps fell in 61 % of its training episodes with 1024 envs, 72 % with
    # 2048 (experiments/RESULTS.md, runs 1-2); members fill the GPU instead.
    "gpu": {"num_envs": 1024, "total_env_steps": 20_000_000, "updates_per_chunk": 10,
            "eval_episodes": 1000, "stages": 4},
}


@dataclasses.dataclass(frozen=True)
class Member:
    family: str  # "single" or "general"
    variant: str
    seed: int
    motion_id: int  # -1 for general

    @property
    def label(self) -> str:
        head = f"single-m{self.motion_id}" if self.family == "single" else "general"
        return f"{head}-{self.variant}-s{self.seed}"


def parse_list(text: str, name: str, kind: type = int) -> list:
    """A comma-separated CLI list of `kind` values; bad input names the flag."""
    try:
        return [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(f"{name}: expected comma-separated {kind.__name__} values, "
                          f"got {text!r}") from None


def _variants(text: str, name: str) -> list[str]:
    names = list(VARIANTS) if text == "all" else [v.strip() for v in text.split(",") if v.strip()]
    for v in names:
        if v not in VARIANTS:
            raise ConfigError(f"{name}: unknown variant {v!r} (known: {', '.join(VARIANTS)}, all)")
    return names


def build_members(args) -> list[Member]:
    members = []
    if args.family in ("single", "both"):
        for v in _variants(args.variants, "--variants"):
            for s in parse_list(args.seeds, "--seeds"):
                members.append(Member("single", v, s, args.motion))
    if args.family in ("general", "both"):
        variants = args.general_variants or args.variants
        seeds = args.general_seeds or args.seeds
        for v in _variants(variants, "--general-variants"):
            for s in parse_list(seeds, "--general-seeds"):
                members.append(Member("general", v, s, -1))
    if not members:
        raise ConfigError("--family: no members to train")
    if len({m.label for m in members}) != len(members):
        raise ConfigError("--seeds: repeated member (same family, variant and seed)")
    return members


def parse_init_variant(text: str | None) -> dict[str, str] | str | None:
    """--init-variant: "V" (every member from variant V) or "A=V,B=W" (member
    variant -> source variant; unnamed variants keep their own)."""
    if text is None or "=" not in text:
        if text is not None and text not in VARIANTS:
            raise ConfigError(f"--init-variant: expected one of {', '.join(VARIANTS)} "
                              f"or MEMBER=SOURCE pairs, got {text!r}")
        return text
    mapping = {}
    for pair in text.split(","):
        member, _, source = pair.partition("=")
        member, source = member.strip(), source.strip()
        for name in (member, source):
            if name not in VARIANTS:
                raise ConfigError(f"--init-variant: {name!r} in {pair!r} is not one of "
                                  f"{', '.join(VARIANTS)}")
        if member in mapping:
            raise ConfigError(f"--init-variant: {member!r} mapped twice")
        mapping[member] = source
    return mapping


def parse_init_label(text: str | None, members: list[Member]) -> dict[str, str]:
    """--init-label "PATTERN=SOURCE,...": member label -> source label, where
    PATTERN is a shell-style pattern over the member labels (e.g.
    "general-*=single-m0-baseline-s0"). A pattern that matches no member is an
    error; a member matched twice takes the first pair."""
    if text is None:
        return {}
    mapping: dict[str, str] = {}
    for pair in text.split(","):
        pattern, sep, source = (x.strip() for x in pair.partition("="))
        if not sep or not pattern or not source:
            raise ConfigError(f"--init-label: expected PATTERN=SOURCE pairs, got {pair!r}")
        matched = [m.label for m in members if fnmatch.fnmatchcase(m.label, pattern)]
        if not matched:
            raise ConfigError(f"--init-label: {pattern!r} matches no member (members: "
                              f"{', '.join(m.label for m in members)})")
        for label in matched:
            mapping.setdefault(label, source)
    return mapping


def find_init_sources(init_from: Path | None, members: list[Member],
                      variant: dict[str, str] | str | None,
                      motion: int | None = None,
                      label: dict[str, str] | None = None) -> list[dict] | None:
    """Per member: {"path": learner export, "meta", "total_env_steps"} in `init_from`
    (see the module docstring), or None without --init-from. `variant`: as
    parse_init_variant returns; `label`: as parse_init_label returns (it takes
    precedence over `variant` and `motion`). Missing ones are an error naming
    the path."""
    if init_from is None:
        return None
    if not (init_from / "policies").is_dir():
        raise ConfigError(f"--init-from: {init_from} holds no policies/ folder "
                          "(expected a train_reference run directory)")
    sources = []
    for m in members:
        source_variant = (variant.get(m.variant, m.variant) if isinstance(variant, dict)
                          else variant or m.variant)
        src = dataclasses.replace(m, variant=source_variant)
        if motion is not None and m.family == "single":
            src = dataclasses.replace(src, motion_id=motion)
        source_label = (label or {}).get(m.label, src.label)
        path = init_from / "policies" / source_label / "learner"
        step = checkpoint.latest_step(path)
        if step is None:
            raise ConfigError(f"--init-from: no learner export for {m.label} at {path}")
        meta = checkpoint.read_meta(path, step)
        total = meta.get("total_env_steps", meta.get("env_steps", 0.0))
        sources.append({"path": path, "meta": meta, "total_env_steps": float(total)})
    return sources


def load_dataset(spec: str, generate_num: int | None, seed: int):
    """('default' | path) -> (MotionSet, dataset meta); generates a missing path when
    --generate N is given."""
    from ressafe_jax.motions import load_or_generate

    recipe = {"num": generate_num, "seed": seed} if generate_num and spec != "default" else None
    motions = load_or_generate(spec, recipe, field="--dataset")
    return motions, {"path": "default" if spec == "default" else str(spec), "generate": recipe}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(prog="python -m ressafe_jax.train_reference",
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--family", default="single", choices=("single", "general", "both"))
    parser.add_argument("--variants", default="baseline",
                        help="comma-separated (baseline, baseline_star, safety50, safety100) or all")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--general-variants", default=None, help="default: --variants")
    parser.add_argument("--general-seeds", default=None, help="default: --seeds")
    parser.add_argument("--motion", type=int, default=0, help="single family: motion index")
    parser.add_argument("--dataset", default="default", help="'default' or a .npz path")
    parser.add_argument("--generate", type=int, default=None,
                        help="generate N motions into --dataset if it is missing")
    parser.add_argument("--dataset-seed", type=int, default=0)
    parser.add_argument("--preset", default="auto", choices=("auto", "cpu", "gpu"),
                        help="sizes; auto: gpu when JAX sees an accelerator")
    parser.add_argument("--envs", type=int, default=None, help="envs per member")
    parser.add_argument("--steps", type=int, default=None, help="env steps per member")
    parser.add_argument("--stages", type=int, default=None,
                        help="policy checkpoints exported per member, evenly spaced")
    parser.add_argument("--eval-episodes", type=int, default=None,
                        help="episodes per condition (0: skip the evaluation)")
    parser.add_argument("--eval-push-vmax", type=float, default=0.0,
                        help="evaluation pushes U(0, v) m/s every 4 s (default 0: none)")
    parser.add_argument("--time-limit", type=float, default=None,
                        help="stop training after the chunk that ends this many seconds in "
                        "(compile included) and export it as the final stage; for runs that "
                        "must fit a budget (a GPU call)")
    parser.add_argument("--checkpoint-every", type=int, default=0,
                        help="full training-state checkpoint every N chunks (0: at the end)")
    parser.add_argument("--member-mode", default="auto", choices=("auto", "vmap", "map"),
                        help="members batched (vmap) or in sequence (map) in one program; "
                        "auto: map on the CPU, vmap on an accelerator")
    parser.add_argument("--init-from", type=Path, default=None,
                        help="warm-start every member from this earlier run's learner exports")
    parser.add_argument("--init-variant", default=None,
                        help="with --init-from: take the learner of this variant (same "
                        "family, motion, seed) instead of the member's own; or "
                        "MEMBER=SOURCE pairs, e.g. safety50=baseline_star,safety100=baseline_star")
    parser.add_argument("--init-motion", type=int, default=None,
                        help="with --init-from: single-motion members take the learner of "
                        "this motion (same variant, seed) instead of their own")
    parser.add_argument("--init-label", default=None,
                        help="with --init-from: PATTERN=SOURCE pairs, members whose label "
                        "matches PATTERN take SOURCE's learner, e.g. "
                        "'general-*=single-m0-baseline-s0' (overrides --init-variant/motion)")
    parser.add_argument("--run", default="default")
    parser.add_argument("--root", type=Path, default=Path("experiments/reference"))
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("overrides", nargs="*", help="env.<field>=v or ppo.<field>=v")
    args = parser.parse_args(argv)

    preset_name = args.preset
    if preset_name == "auto":
        preset_name = "cpu" if jax.default_backend() == "cpu" else "gpu"
    preset = PRESETS[preset_name]
    env_over = [o[4:] for o in args.overrides if o.startswith("env.")]
    ppo_over = [o[4:] for o in args.overrides if o.startswith("ppo.")]
    bad = [o for o in args.overrides if not o.startswith(("env.", "ppo."))]
    if bad:
        raise ConfigError(f"{bad[0]}: overrides must start with env. or ppo.")
    env_cfg = override(REFERENCE_ENV, env_over)
    ppo_cfg = PPOConfig(**_PPO, num_envs=args.envs or preset["num_envs"],
                        total_env_steps=args.steps or preset["total_env_steps"],
                        updates_per_chunk=preset["updates_per_chunk"])
    ppo_cfg = override(ppo_cfg, ppo_over)
    stages = args.stages if args.stages is not None else preset["stages"]
    eval_episodes = (args.eval_episodes if args.eval_episodes is not None
                     else preset["eval_episodes"])
    if args.time_limit is not None and args.time_limit <= 0:
        raise ConfigError(f"--time-limit: must be positive seconds, got {args.time_limit}")
    if stages < 1:
        raise ConfigError(f"--stages: must be >= 1, got {stages}")
    if eval_episodes < 0:
        raise ConfigError(f"--eval-episodes: must be >= 0, got {eval_episodes}")
    members = build_members(args)
    motions, dataset_meta = load_dataset(args.dataset, args.generate, args.dataset_seed)
    if not 0 <= args.motion < motions.num_motions:
        raise ConfigError(f"--motion: {args.motion} not in [0, {motions.num_motions})")

    for flag, value in (("--init-variant", args.init_variant),
                        ("--init-motion", args.init_motion),
                        ("--init-label", args.init_label)):
        if value is not None and args.init_from is None:
            raise ConfigError(f"{flag}: needs --init-from")
    init_variant = parse_init_variant(args.init_variant)
    if args.init_motion is not None and args.init_motion < 0:
        raise ConfigError(f"--init-motion: must be a motion index >= 0, got {args.init_motion}")
    init_label = parse_init_label(args.init_label, members)
    sources = find_init_sources(args.init_from, members, init_variant, args.init_motion,
                                init_label)

    run_dir = choose_run_dir(args.root, args.run, args.resume, args.overwrite)
    run_dir.mkdir(parents=True, exist_ok=True)
    num_chunks = ppo_cfg.num_chunks
    stage_chunks = sorted({max(1, round(num_chunks * (i + 1) / stages)) for i in range(stages)})
    device = jax.devices()[0]
    config = {"members": [dataclasses.asdict(m) | {"label": m.label} for m in members],
              "env": to_dict(env_cfg), "ppo": to_dict(ppo_cfg), "preset": preset_name,
              "dataset": dataset_meta, "num_motions": motions.num_motions,
              "stage_chunks": stage_chunks, "eval_episodes": eval_episodes,
              "device": f"{device.platform}:{device.device_kind}", "argv": sys.argv[1:],
              "init_from": {m.label: str(src["path"]) for m, src in zip(members, sources)}
              if sources else None}
    write_json(run_dir / "config.json", config)
    print(f"[train_reference] {len(members)} members x {ppo_cfg.num_envs} envs, "
          f"{ppo_cfg.total_env_steps:,} env steps each ({num_chunks} chunks), "
          f"{motions.num_motions} motions, on {config['device']} -> {run_dir}", flush=True)

    def env_fn(p):
        return G1TrackingEnv(motions, env_cfg, p)

    weighted = env_cfg.start.uses_hazard  # failure-weighted starts or motions

    def curriculum(hp, stats):
        hp = {**hp, "push_vmax": R.push_curriculum(hp["push_vmax"], stats, env_cfg.push)}
        if weighted:  # failure-weighted start frames and/or motions (StartConfig)
            steps = stats["steps"]
            hp["start_hazard"] = start.update_hazard(
                hp["start_hazard"], steps["motion"], steps["frame"], steps["terminated"],
                motions.length, env_cfg.start)
        return hp

    base_params = default_params(env_cfg)
    if weighted:
        base_params["start_hazard"] = np.asarray(start.init_hazard(motions.num_motions,
                                                                   env_cfg.start))
    member_params = [{**base_params, **VARIANTS[m.variant], "motion_id": float(m.motion_id)}
                     for m in members]
    if sources:  # the curricula go on where the source left them
        for p, src in zip(member_params, sources):
            src_params = src["meta"]["env_params"]
            p["push_vmax"] = float(src_params["push_vmax"])
            # A source without a hazard table (runs before gpu-b) starts from zeros.
            if weighted and np.shape(src_params.get("start_hazard")) == \
                    np.shape(p["start_hazard"]):
                p["start_hazard"] = np.asarray(src_params["start_hazard"], np.float32)
    ppo = make_ppo(env_fn, ppo_cfg, base_params, episode_length=10_000,
                   env_curriculum=curriculum,
                   curriculum_keys=("motion", "frame") if weighted else ())
    runner = Runner(ppo, num_members=len(members), member_mode=args.member_mode)
    keys = jnp.stack([jax.random.PRNGKey(m.seed) for m in members])
    hparams = stack_hparams([default_hparams(ppo_cfg, p) for p in member_params])
    clip = jax.device_get(motions.select([args.motion]))  # what single-motion exports keep
    init_steps = [src["total_env_steps"] for src in sources] if sources else [0.0] * len(members)
    init_fn = None
    if sources:
        one = jax.tree_util.tree_map(lambda x: x[0], hparams)
        target = jax.eval_shape(lambda k: ppo.learner_state(ppo.init(k, one)), keys[0])
        learners = [checkpoint.restore_learner(src["path"], target)[0] for src in sources]
        stacked = stack_hparams(learners)  # any trees: one leading member axis
        init_fn = lambda state: warm_start(state, stacked)

    base_meta = {"kind": "g1-reference", "env_config": to_dict(env_cfg), "ppo": to_dict(ppo_cfg),
                 "dataset": dataset_meta, "obs_size": {k: list(v) for k, v in
                                                       ppo.net.obs_size.items()},
                 "action_size": ppo.net.action_size,
                 "action_low": np.asarray(ppo.action_bounds[0]).tolist(),
                 "action_high": np.asarray(ppo.action_bounds[1]).tolist()}

    def export(chunk: int, state, last: bool) -> None:
        if chunk not in stage_chunks and not last:
            return
        policies = jax.device_get(runner.policy_params(state))
        learners = jax.device_get(runner.learner_state(state)) if last else None
        env_params = jax.device_get(state.hparams["env"])
        env_steps = np.asarray(state.env_steps)
        for i, m in enumerate(members):
            out = run_dir / "policies" / m.label
            if (checkpoint.checkpoint_dir(out) / str(chunk)).is_dir():
                continue  # resumed run: this stage is already exported
            meta = {**base_meta, "label": m.label, "family": m.family, "variant": m.variant,
                    "seed": m.seed, "motion_id": m.motion_id, "chunk": chunk,
                    "env_steps": float(env_steps[i]),
                    "total_env_steps": float(env_steps[i]) + init_steps[i],
                    "init_from": str(sources[i]["path"]) if sources else None,
                    "env_params": {k: np.asarray(v[i]).tolist() for k, v in env_params.items()}}
            member = lambda tree: jax.tree_util.tree_map(lambda x: x[i], tree)
            checkpoint.save_policy(out, chunk, member(policies), meta)
            if learners is not None:
                checkpoint.save_learner(out / "learner", chunk, member(learners), meta)
            if m.family == "single" and not (out / "motion.npz").exists():
                save_motions(out / "motion.npz", clip)

    t0 = time.perf_counter()
    state, history = runner.train(
        keys, hparams, run_dir / "train", resume=args.resume,
        meta={"experiment": "train_reference", "members": [m.label for m in members]},
        checkpoint_every=args.checkpoint_every, desc="reference",
        progress=not args.no_progress, on_chunk=export, init_fn=init_fn,
        time_limit_s=args.time_limit)
    train_seconds = time.perf_counter() - t0
    sps = steps_per_second(history)
    summary = {"train_seconds": train_seconds, "env_steps_per_second": sps,
               "env_steps_per_second_with_compile": steps_per_second(history, skip_first=False),
               "env_steps_per_member": float(np.mean(np.asarray(state.env_steps))),
               "total_env_steps": (np.asarray(state.env_steps) + np.asarray(init_steps)).tolist(),
               "final_push_vmax": np.asarray(state.hparams["env"]["push_vmax"]).tolist(),
               "members": [m.label for m in members]}
    if history:
        last = history[-1]
        summary["final"] = {k: last[k] for k in ("episode/return", "episode/length",
                                                 "episode/termination_rate",
                                                 "env/e_pos_l_mm") if k in last}
    print(f"[train_reference] trained in {train_seconds:.0f} s, {sps:,.0f} env-steps/s "
          f"(all members, compile excluded)", flush=True)

    rows = []
    if eval_episodes:
        from ressafe_jax.evaluate import evaluate_policies, markdown_table

        policies = runner.policy_params(state)
        eval_vmax = float(args.eval_push_vmax)
        apply_fn = lambda params, obs: ppo.policy(params, obs, None)  # deterministic
        t1 = time.perf_counter()
        results = evaluate_policies(motions, env_cfg, apply_fn, policies,
                                    [m.motion_id if m.family == "single" else None
                                     for m in members], eval_episodes,
                                    jax.random.PRNGKey(12345), {"push_vmax": eval_vmax})
        summary["eval_seconds"] = time.perf_counter() - t1
        for m, res in zip(members, results):
            rows.append({"label": m.label, "family": m.family, "variant": m.variant,
                         "seed": m.seed, "motion_id": m.motion_id, "push_vmax": eval_vmax,
                         "payload_max_kg": 3.0, **res})
        table = markdown_table([(r["label"], r) for r in rows])
        (run_dir / "results.md").write_text(
            f"Evaluation: {eval_episodes} episodes per condition, pushes v_max "
            f"{eval_vmax:.2f} m/s, {config['device']}.\n\n" + table)
        print(table)
    write_json(run_dir / "results.json", {"summary": summary, "rows": rows, "config": config})
    try:  # training.png, and per_motion.png where a member played several motions
        from ressafe_jax.plots import per_motion_figure, reference_training_figure
        reference_training_figure(history, [m.label for m in members], run_dir / "training.png")
        per_motion_figure(rows, run_dir / "per_motion.png")
    except Exception as err:  # a plot must never lose a finished run
        print(f"[train_reference] figures not all written: {err}")
    print(f"[train_reference] wrote {run_dir}")
    return {"summary": summary, "rows": rows, "run_dir": str(run_dir)}


if __name__ == "__main__":
    try:
        main()
    except (ConfigError, FileNotFoundError, FileExistsError, checkpoint.CheckpointError) as err:
        sys.exit(f"error: {err}")
