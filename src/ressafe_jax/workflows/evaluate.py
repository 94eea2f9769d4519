"""Evaluating policy folders: tracking policies and safety filters alike, the policies
that share a program as one vmapped group (`evaluation.g1`). `python -m
ressafe_jax.evaluate` is its command line (`cli/evaluate.py`).

A tracking policy (task g1-reference) runs alone; a filter (g1-residual, g1-dh) runs
around the reference checkpoints its meta names, or around `references` (a filter with
references it was not trained with: the generalisation experiment), one result row per
(filter, reference); `with_reference` adds each reference alone on the same episodes.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from ressafe_jax.config import ConfigError, override
from ressafe_jax.envs.g1 import G1EnvConfig, G1TrackingEnv
from ressafe_jax.evaluation.g1 import (
    CONDITIONS,
    DELTA_THRESHOLD,
    PUSH_CAP,
    by_split,
    check_conditions,
    evaluate_filters,
    evaluate_policies,
    evaluation_config,
    evaluation_overrides,
    with_zero_policy,
)
from ressafe_jax.policies import (
    clip_digest,
    load_motions,
    load_policy,
    policy_fn,
    reference_env_config,
    reference_motion_id,
)
from ressafe_jax.tasks.g1_filter import filter_setup, make_filter, reference_specs

REFERENCE_KINDS = ("g1-reference",)
FILTER_KINDS = ("g1-residual", "g1-dh")
DYNAMICS = ("trained", "nominal")



def load_rollout_env(policy_dir: Path, payload_max: float = 0.0):
    """For scripted rollouts of one exported single-motion tracking policy: (env, act,
    motions), `act(obs) -> action` deterministic, the env of its config playing its
    clip from `reset_to(key, 0, 0)`, payloads U(0, payload_max) kg, pushes off."""
    params, meta, _, folder = load_policy(policy_dir, REFERENCE_KINDS)
    motions = load_motions(folder, meta)
    env = G1TrackingEnv(motions, evaluation_config(reference_env_config(meta)),
                        {"motion_id": 0.0, "payload_max_mass": payload_max, "push_vmax": 0.0})
    apply = policy_fn(meta)
    return env, (lambda obs: apply(params, obs)), motions


def evaluate_dirs(policy_dirs: list, num_episodes: int, seed: int = 0,
                  push_vmax: float = 0.0, payload_max: float = 3.0,
                  dynamics: str = "trained", references: list | None = None,
                  with_reference: bool = False,
                  threshold: float = DELTA_THRESHOLD, push_cap: float = PUSH_CAP,
                  conditions=CONDITIONS, env_class=G1TrackingEnv,
                  per_episode: bool = False, fall_tests=None,
                  push_interval: float | None = None) -> list[dict]:
    """Evaluates policy folders ("DIR[@STEP]"); tracking policies and filters alike
    (module docstring). Policies that share a program run as one vmapped group.
    env_class: the simulator (`workflows.transfer.native_env`: native MuJoCo);
    per_episode: keep each episode's outcome (`evaluation.g1.summarize`); fall_tests:
    the fall tests that end an episode (`evaluation.g1.FALL_TESTS`), push_interval the
    seconds between kicks in the pushed conditions (None: each policy's own)."""
    if dynamics not in DYNAMICS:
        raise ConfigError(f"--dynamics: expected one of {', '.join(DYNAMICS)}, got {dynamics!r}")
    conditions = check_conditions(conditions)
    loaded = [load_policy(d, REFERENCE_KINDS + FILTER_KINDS) for d in policy_dirs]
    common = dict(num_episodes=num_episodes, key=jax.random.PRNGKey(seed),
                  env_params={"push_vmax": push_vmax}, payload_max=payload_max,
                  dynamics=dynamics, push_cap=push_cap, conditions=conditions,
                  env_class=env_class, per_episode=per_episode,
                  fall_tests=None if fall_tests is None else tuple(fall_tests),
                  push_interval=push_interval)
    common["overrides"] = evaluation_overrides(common["fall_tests"], push_interval)
    rows = []
    for items in _groups(loaded).values():
        if items[0][1]["kind"] in REFERENCE_KINDS:
            rows += _evaluate_tracking(items, **common)
        else:
            rows += _evaluate_filter_group(items, references, with_reference, threshold,
                                           **common)
    return rows


def _groups(loaded) -> dict:
    """Policies that can share one vmapped program: the same kind, env, network and
    references, and the same clip (single-motion policies, by `clip_digest`). Groups
    keep the order of their first member; members keep theirs."""
    groups: dict[str, list] = {}
    for item in loaded:
        params, meta, step, folder = item
        sig = json.dumps([meta["kind"], meta.get("task_meta", {}).get("env_config"),
                          meta["ppo"]["hidden_sizes"], meta["obs_size"],
                          meta.get("task_meta", {}).get("references"),
                          clip_digest(folder)], sort_keys=True, default=str)
        groups.setdefault(sig, []).append(item)
    return groups


def env_for(meta: dict, dynamics: str, overrides: dict | None = None) -> G1EnvConfig:
    """A tracking policy's env config, its dynamics randomisation on or off, and an
    evaluation's own `overrides` (`evaluation.g1.evaluation_overrides`)."""
    cfg = reference_env_config(meta)
    if dynamics == "nominal":
        cfg = override(cfg, {"randomization.dynamics": False})
    return override(cfg, overrides or {})


def _row(meta, step, folder, seconds, common) -> dict:
    return {"policy": str(folder), "label": meta.get("label", Path(folder).name),
            "kind": meta["kind"], "step": step, "env_steps": meta.get("env_steps"),
            "total_env_steps": meta.get("total_env_steps"),
            **_condition_fields(common), "eval_seconds": seconds}


def _condition_fields(common) -> dict:
    fields = {"push_vmax": common["env_params"]["push_vmax"], "push_cap": common["push_cap"],
              "payload_max_kg": common["payload_max"], "dynamics": common["dynamics"]}
    if common["fall_tests"] is not None:
        fields["fall_tests"] = list(common["fall_tests"])
    if common["push_interval"] is not None:
        fields["push_interval_s"] = common["push_interval"]
    return fields


def _evaluate_tracking(items, **common) -> list[dict]:
    params0, meta0, _, folder0 = items[0]
    motions = load_motions(folder0, meta0)
    ids = [reference_motion_id(folder, meta) for _, meta, _, folder in items]
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[it[0] for it in items])
    t0 = time.perf_counter()
    env_config = env_for(meta0, common["dynamics"], common["overrides"])
    results = evaluate_policies(motions, env_config,
                                policy_fn(meta0), stacked, ids, common["num_episodes"],
                                common["key"], common["env_params"], common["payload_max"],
                                common["push_cap"], common["conditions"], common["env_class"],
                                common["per_episode"])
    seconds = time.perf_counter() - t0
    return [{**_row(meta, step, folder, seconds, common), "motion_id": mid, **res}
            for (_, meta, step, folder), mid, res in zip(items, ids, results)]


def _evaluate_filter_group(items, references, with_reference, threshold, **common):
    meta0 = items[0][1]
    specs = references or reference_specs(meta0["task_meta"], near=items[0][3])
    setup = filter_setup(specs, meta0["task_meta"]["filter_env_overrides"],
                         dynamics=common["dynamics"], evaluation=common["overrides"])
    kind = meta0["task_meta"]["filter"]  # "residual" or "dh"
    actor_obs = meta0["task_meta"]["actor_obs"]
    act = policy_fn(meta0)
    stacked = jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *[it[0] for it in items])
    ids = [setup["motion_id"]] * (len(items) + with_reference)
    refs = list(range(setup["reference"].num_checkpoints))
    dh = meta0["task_meta"].get("dh")  # the DH's plane (None: box, older exports)
    build = lambda p_env: make_filter(kind, setup, {"env": p_env}, actor_obs, evaluation=True,
                                      dh=dh, env_class=common["env_class"])
    args = (setup["motions"], ids, common["num_episodes"], common["key"],
            common["env_params"], common["payload_max"], threshold, common["push_cap"],
            common["conditions"], common["per_episode"])
    if with_reference:
        stacked = with_zero_policy(stacked)
    t0 = time.perf_counter()
    results = evaluate_filters(build, act, stacked, refs, *args)
    seconds = time.perf_counter() - t0
    rows = []
    for (_, meta, step, folder), per_ref in zip(items, results):
        for r, res in zip(refs, per_ref):
            rows.append({**_row(meta, step, folder, seconds, common),
                         "reference": setup["reference"].names[r], "reference_index": r,
                         "motion_id": setup["motion_id"], **res})
            rows[-1]["label"] = f"{meta.get('label')} + {_short(setup, r)}"
    if with_reference:
        rows += [reference_row(setup, r, res, common) for r, res in zip(refs, results[-1])]
    split = meta0["task_meta"].get("motion_split")  # a filter trained with motions held out
    return ([{**r, "motion_split": split, "splits": by_split(r, split)} for r in rows]
            if split else rows)


def _short(setup, r) -> str:
    return setup["short_names"][r]


def reference_row(setup, r, res, common) -> dict:
    """A result row of reference checkpoint r alone (`with_zero_policy`)."""
    return {"policy": setup["reference"].names[r], "label": f"{_short(setup, r)} alone",
            "kind": "g1-reference", "reference": setup["reference"].names[r],
            "reference_index": r, "motion_id": setup["motion_id"],
            **_condition_fields(common), **res}
