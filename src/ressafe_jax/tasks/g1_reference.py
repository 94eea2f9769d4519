"""The G1 tracking (reference) policies (`g1-reference`): the paper's pi_ref and its
single-policy baselines, as members of one program:

  baseline       no payload randomisation                 (env payload_max_mass 0)
  baseline_star  payloads U(0, 3) kg on the six arm links (payload_max_mass 3)
  safety50       baseline_star + the safety cost, w = 50  (env safety_weight 50)
  safety100      baseline_star + the safety cost, w = 100 (safety_weight 100)

(the safety cost: envs.g1.config.RewardConfig). Families:

  single   trained and evaluated on one motion (--motion K; the paper's Tables
           1-2); the export keeps that clip as motion.npz
  general  trained on the whole dataset (the generalisation and hardware parts)
  both     single and general members in the same program

Labels: single-m<K>-<variant>-s<seed>, general-<variant>-s<seed>. Reference
training is finished (experiments/reference); this task continues exports
(`--init`) and trains new ones.

The env: actions offset from the reference motion (a = 0 PD-tracks the clip),
the push curriculum on the fall rate (episodes end with the clip) and start
frames weighted towards where training falls (StartConfig); the start-hazard
table and v_max are the members' curriculum state, exported in each meta.
The PPO settings are rsl_rl/BeyondMimic's for tracking.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import numpy as np

from ressafe_jax.config import ConfigError, override_in, to_dict
from ressafe_jax.envs.base import innermost
from ressafe_jax.envs.g1 import G1EnvConfig, G1TrackingEnv, PushConfig, StartConfig, start
from ressafe_jax.envs.g1 import randomize as R
from ressafe_jax.envs.g1.config import check_env_hparams, set_traced_defaults, split_env_overrides
from ressafe_jax.evaluation.g1 import evaluate_policies, markdown_table
from ressafe_jax.motions import load_or_generate
from ressafe_jax.motions.dataset import save
from ressafe_jax.ppo.train import Curriculum
from ressafe_jax.tasks.base import Member, Options, Task, TaskSpec, option

VARIANTS = {
    "baseline": {"payload_max_mass": 0.0, "safety_weight": 0.0},
    "baseline_star": {"payload_max_mass": 3.0, "safety_weight": 0.0},
    "safety50": {"payload_max_mass": 3.0, "safety_weight": 50.0},
    "safety100": {"payload_max_mass": 3.0, "safety_weight": 100.0},
}
REFERENCE_ENV = G1EnvConfig(action_offset="reference",
                            push=PushConfig(curriculum="fall_rate"),
                            start=StartConfig(sampling="failures"))
REFERENCE_PPO = dict(rollout_length=24, num_minibatches=4, num_epochs=5, learning_rate=1e-3,
                     lr_schedule="adaptive", desired_kl=0.01, entropy_coef=0.005,
                     init_std=0.3, max_grad_norm=1.0, gamma=0.99, gae_lambda=0.95)
PRESETS = {
    "cpu": {"num_envs": 32, "total_env_steps": 30_720, "updates_per_chunk": 5,
            "eval_episodes": 32, "stages": 2},
    # 1024 envs per member: members fill the GPU (experiments/reference/README.md).
    "gpu": {"num_envs": 1024, "total_env_steps": 20_000_000, "updates_per_chunk": 10,
            "eval_episodes": 1000, "stages": 4},
}
EPISODE_LENGTH = 10_000  # the clip's end ends episodes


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


@dataclasses.dataclass(frozen=True)
class ReferenceOptions(Options):
    """g1-reference's own settings (`tasks.make("g1-reference", ...)`, or its flags)."""

    family: str = option("single", "single-motion or general policies, or both",
                         choices=("single", "general", "both"))
    variants: str = option("baseline", "comma-separated (baseline, baseline_star, safety50, "
                           "safety100) or all")
    general_variants: str | None = option(None, "the general family's variants (None: "
                                          "--variants)")
    general_seeds: str | None = option(None, "the general family's seeds (None: --seeds)")
    motion: int = option(0, "single family: motion index")
    dataset: str = option("default", "'default' or a .npz path")
    generate: int | None = option(None, "generate N motions into --dataset if it is missing")
    dataset_seed: int = option(0, "the seed of a generated --dataset")
    eval_push_vmax: float = option(0.0, "evaluation pushes U(0, v) m/s every 4 s in the "
                                   "payload and no_payload conditions")


def members(options: ReferenceOptions, seeds: list[int], task: Task) -> list[Member]:
    """Variants x seeds of the chosen families."""
    out = []
    if options.family in ("single", "both"):
        for v in _variants(options.variants, "--variants"):
            for s in seeds:
                out.append(_member("single", v, s, options.motion))
    if options.family in ("general", "both"):
        for v in _variants(options.general_variants or options.variants, "--general-variants"):
            general = (parse_list(options.general_seeds, "--general-seeds")
                       if options.general_seeds else seeds)
            for s in general:
                out.append(_member("general", v, s, -1))
    return out


def _member(family: str, variant: str, seed: int, motion: int) -> Member:
    head = f"single-m{motion}" if family == "single" else "general"
    return Member(label=f"{head}-{variant}-s{seed}", seed=seed,
                  hparams={"env": {**VARIANTS[variant], "motion_id": float(motion)}},
                  info={"family": family, "variant": variant, "motion_id": motion})


def load_dataset(spec: str, generate_num: int | None, seed: int):
    """('default' | path) -> (MotionSet, dataset meta); generates a missing path when
    --generate N is given."""

    recipe = {"num": generate_num, "seed": seed} if generate_num and spec != "default" else None
    motions = load_or_generate(spec, recipe, field="--dataset")
    return motions, {"path": "default" if spec == "default" else str(spec), "generate": recipe}


def build(options: ReferenceOptions, ppo, overrides: dict) -> Task:
    if not (math.isfinite(options.eval_push_vmax) and options.eval_push_vmax >= 0):
        raise ConfigError(f"--eval-push-vmax: must be a finite number >= 0, got "
                          f"{options.eval_push_vmax}")
    if overrides["filter"]:
        raise ConfigError(f"filter.{next(iter(overrides['filter']))}: g1-reference has no "
                          "safety filter")
    static, traced = split_env_overrides(overrides["env"])
    env_cfg = override_in("env", REFERENCE_ENV, static)
    motions, dataset = load_dataset(options.dataset, options.generate, options.dataset_seed)
    if not 0 <= options.motion < motions.num_motions:
        raise ConfigError(f"--motion: {options.motion} not in [0, {motions.num_motions})")
    weighted = env_cfg.start.uses_hazard
    curriculum_init = {"push_vmax": env_cfg.push.vmax_init}
    if weighted:
        curriculum_init["start_hazard"] = np.asarray(
            start.init_hazard(motions.num_motions, env_cfg.start))

    def env_fn(p):
        return G1TrackingEnv(motions, env_cfg, {**p["env"], **p["curriculum"]})

    def update(c, hp, stats):
        c = {**c, "push_vmax": R.push_curriculum(c["push_vmax"], stats, env_cfg.push)}
        if weighted:
            steps = stats["steps"]
            c["start_hazard"] = start.update_hazard(c["start_hazard"], steps["motion"],
                                                    steps["frame"], steps["terminated"],
                                                    motions.length, env_cfg.start)
        return c

    record = (lambda s: {"motion": innermost(s).info["motion"],
                         "frame": innermost(s).info["frame"]}) if weighted else None
    clip = motions.select([options.motion])
    env_hparams = {"payload_max_mass": 3.0, "safety_weight": 0.0, "motion_id": -1.0}
    set_traced_defaults(env_hparams, traced, ("payload_max_mass", "safety_weight"))
    task = Task(name="g1-reference", env_fn=env_fn, ppo=ppo, hparams={"env": env_hparams},
                episode_length=EPISODE_LENGTH, curriculum=Curriculum(update, record),
                curriculum_init=curriculum_init, table=_table,
                meta={"env_config": to_dict(env_cfg), "dataset": dataset},
                on_export=lambda m, out: _save_clip(m, out, clip),
                check_hparams=lambda hp: check_env_hparams(hp["env"]),
                training_panels=TRAINING_PANELS)
    task.evaluate = lambda ppo_, policies, ms, episodes: _evaluate(
        motions, env_cfg, ppo_, policies, ms, episodes, options.eval_push_vmax)
    return task


def _save_clip(member: Member, out, clip) -> None:
    if member.info["family"] == "single" and not (out / "motion.npz").exists():
        save(out / "motion.npz", clip)


def _evaluate(motions, env_cfg, ppo, policies, ms, episodes, push_vmax) -> list[dict]:
    ids = [m.info["motion_id"] if m.info["family"] == "single" else None for m in ms]
    results = evaluate_policies(motions, env_cfg, lambda p, obs: ppo.policy(p, obs), policies,
                                ids, episodes, jax.random.PRNGKey(12345),
                                {"push_vmax": push_vmax})
    return [{"label": m.label, "seed": m.seed, **m.info, "push_vmax": push_vmax,
             "payload_max_kg": 3.0, **res} for m, res in zip(ms, results)]


def _table(rows: list[dict]) -> str:
    return markdown_table([(r["label"], r) for r in rows])


TRAINING_PANELS = (("episode/return", "episode return"), ("env/e_pos_l_mm", "E_pos-l (mm)"),
                   ("episode/termination_rate", "fall rate of finished episodes"),
                   ("curriculum/push_vmax", "push v_max (m/s)"))


REFERENCE = TaskSpec(name="g1-reference",
                     summary="G1 tracking policies: Baseline, Baseline*, Safety(w); single/general",
                     ppo=REFERENCE_PPO, presets=PRESETS, build=build, members=members,
                     options=ReferenceOptions, root="reference")
