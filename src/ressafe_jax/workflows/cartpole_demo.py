"""The cart-pole demo (`make cartpole-demo`, `ressafe_jax.cli.cartpole_demo`): the paper's
running example (Section 3, Fig. 3) end to end.

Stages, each one pipeline run (`ressafe_jax.pipeline`) with one member per seed:
the reference policy on the task (reach p = 0.6), then the DH filter and the
residual filter around it (constraint p <= 0.5; member k filters seed k's
reference), then all three evaluated on the same initial states, and Fig. 3.

    python -m ressafe_jax.cartpole_demo --run default [--resume|--overwrite] [key=value ...]

Evaluation sets (same initial states for every policy of a set):
  "train"  the training start distribution (tasks.cartpole.TRAIN_START):
           p ~ U(-0.8, 0.2), theta ~ U(-0.05, 0.05), p_dot, theta_dot ~ U(-0.3, 0.3)
  "wide"   wider than training (tasks.cartpole.WIDE_START): p ~ U(-1.0, 0.2),
           p_dot, theta_dot ~ U(-0.4, 0.4), theta as in training
DH is evaluated as the paper does: the min-norm projection of a_ref onto its set.
metrics.json holds per seed and set the safety rate, final position and task cost
of the three policies, mean |u_residual - u_DH| over the states along the
residual's trajectories, and "acceptance": the issue's targets, each measured per
seed with its value and whether it holds (reported, never asserted).

Writes <root>/<run>/{metrics.json, figure.png, config.json,
reference/, dh/, residual/} (each stage folder is a pipeline run folder: its
policies, metrics.jsonl and TensorBoard events).
"""

from __future__ import annotations

import dataclasses
import os
import platform
import threading
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import jaxlib
import numpy as np

from ressafe_jax import pipeline, results
from ressafe_jax.config import check, to_dict
from ressafe_jax.envs.cartpole import CartPoleConfig
from ressafe_jax.filters.hyperplane import INPUT_MODES, PLANES
from ressafe_jax.plots import cartpole_figure
from ressafe_jax.policies import load_policy, load_reference, policy_fn
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.results import write_json
from ressafe_jax.tasks import cartpole as tasks
from ressafe_jax.tasks.base import Member

KINDS = ("reference", "dh", "residual")


@dataclasses.dataclass(frozen=True)
class CartPoleDemoConfig:
    cartpole: CartPoleConfig = tasks.task_config()
    reference: PPOConfig = PPOConfig(**tasks.REFERENCE_PPO)
    dh: PPOConfig = PPOConfig(**tasks.DH_PPO)
    residual: PPOConfig = PPOConfig(**tasks.RESIDUAL_PPO)
    seeds: tuple[int, ...] = (0, 1, 2)
    # The filters' reward weights (tasks.cartpole.RESIDUAL_WEIGHTS / DH_WEIGHTS).
    min_norm_weight: float = tasks.RESIDUAL_WEIGHTS["min_norm_weight"]
    alive_bonus: float = tasks.RESIDUAL_WEIGHTS["alive_bonus"]
    termination_penalty: float = tasks.RESIDUAL_WEIGHTS["termination_penalty"]
    dh_min_norm_weight: float = tasks.DH_WEIGHTS["min_norm_weight"]
    dh_bound_bonus: float = tasks.DH_WEIGHTS["bound_bonus"]
    dh_coverage_weight: float = tasks.DH_WEIGHTS["coverage_weight"]
    dh_input_mode: str = tasks.DH_INPUT_MODE  # training inputs (filters/hyperplane.py)
    dh_random_input_prob: float = tasks.DH_WEIGHTS["random_input_prob"]
    dh_plane: str = tasks.DH_PLANE  # how b is read (filters/hyperplane.py)
    dh_radius: float = tasks.DH_RADIUS  # the anchored plane's and local inputs' scale
    # The "wide" evaluation set (tasks.cartpole.WIDE_START).
    wide_init_position: tuple[float, float] = tasks.WIDE_START["init_position"]
    wide_init_noise: float = tasks.WIDE_START["init_noise"]
    wide_init_velocity: float = tasks.WIDE_START["init_velocity"]
    eval_episodes: int = 1000
    eval_seed: int = 123
    plot_episodes: int = 6
    # The filters' checkpoint selection: validate every this many chunks, keep each
    # seed's best (tasks.cartpole.VALIDATION, selection_score); 0: the last policy.
    select_every: int = 2

    def __post_init__(self):
        for name in ("min_norm_weight", "termination_penalty", "dh_bound_bonus",
                     "dh_min_norm_weight", "dh_coverage_weight", "wide_init_noise",
                     "wide_init_velocity"):
            check(getattr(self, name) >= 0, name, f"must be >= 0, got {getattr(self, name)}")
        check(0.0 <= self.dh_random_input_prob <= 1.0, "dh_random_input_prob",
              f"must be in [0, 1], got {self.dh_random_input_prob}")
        check(self.dh_input_mode in INPUT_MODES[1:], "dh_input_mode",
              f"training inputs: one of {INPUT_MODES[1:]}, got {self.dh_input_mode!r}")
        check(self.dh_plane in PLANES, "dh_plane", f"one of {PLANES}, got {self.dh_plane!r}")
        check(self.dh_radius > 0, "dh_radius", f"must be positive, got {self.dh_radius}")
        lo, hi = self.wide_init_position
        check(lo <= hi < self.cartpole.constraint_position, "wide_init_position",
              f"needs lo <= hi < {self.cartpole.constraint_position}, got "
              f"{self.wide_init_position}")
        check(self.eval_episodes > 0, "eval_episodes", "must be positive")
        check(self.select_every >= 0, "select_every", f"must be >= 0, got {self.select_every}")
        check(len(self.seeds) > 0, "seeds", "needs at least one seed")
        check(len(set(self.seeds)) == len(self.seeds), "seeds", f"repeated in {self.seeds}")
        refuse_no_ops(self)

    def weights(self, kind: str) -> dict:
        common = {"alive_bonus": self.alive_bonus,
                  "termination_penalty": self.termination_penalty}
        if kind == "residual":
            return {**common, "min_norm_weight": self.min_norm_weight}
        return {**common, "bound_bonus": self.dh_bound_bonus,
                "min_norm_weight": self.dh_min_norm_weight,
                "coverage_weight": self.dh_coverage_weight,
                "random_input_prob": self.dh_random_input_prob}

    def eval_sets(self) -> dict[str, CartPoleConfig]:
        wide = dataclasses.replace(self.cartpole, init_position=self.wide_init_position,
                                   init_noise=self.wide_init_noise,
                                   init_velocity=self.wide_init_velocity)
        return {"train": self.cartpole, "wide": wide}


def refuse_no_ops(cfg: CartPoleDemoConfig) -> None:
    """A field the demo never reads, set to another value than its default, is an
    error naming the field that does what it seems to ask: else the run accepts it
    and changes nothing (e.g. reference.seed=11, where seeds= seeds every stage)."""
    defaults = CartPoleDemoConfig.__dataclass_fields__
    for stage in KINDS:
        ppo, default = getattr(cfg, stage), defaults[stage].default
        check(ppo.seed == default.seed, f"{stage}.seed",
              "has no effect: seeds= sets every stage's seeds (member k of each "
              "stage is seed k), e.g. seeds=11,12,13")
        check(ppo.lr_schedule == "adaptive" or ppo.desired_kl == default.desired_kl,
              f"{stage}.desired_kl", f"has no effect with {stage}.lr_schedule="
              f"{ppo.lr_schedule} (only the adaptive schedule reads it)")
        check(ppo.normalize_obs or ppo.obs_std_min == default.obs_std_min,
              f"{stage}.obs_std_min", f"has no effect with {stage}.normalize_obs=false")
    check(cfg.dh_input_mode != "random" or cfg.dh_random_input_prob
          == defaults["dh_random_input_prob"].default, "dh_random_input_prob",
          "has no effect with dh_input_mode=random (every input is uniform)")
    check(cfg.dh_plane in ("anchored", "graded") or cfg.dh_input_mode == "local" or cfg.dh_radius
          == defaults["dh_radius"].default, "dh_radius", "has no effect unless "
          "dh_plane=anchored or dh_input_mode=local")
    check(cfg.cartpole.precision_cost > 0 or cfg.cartpole.precision_width
          == defaults["cartpole"].default.precision_width, "cartpole.precision_width",
          "has no effect with cartpole.precision_cost=0")


def _stage(name: str, task, members, run_dir: Path, options) -> dict:
    """One stage: trained into run_dir/name, or reused when it already finished."""
    stage_dir = run_dir / name
    done = stage_dir / "results.json"
    if done.exists():
        print(f"[{name}] finished earlier, reusing {stage_dir}")
        return results.read(done)
    stage_dir.mkdir(parents=True, exist_ok=True)
    resume = checkpoint.latest_step(pipeline.train_dir(stage_dir)) is not None
    result = pipeline.train_members(task, members, stage_dir,
                                    dataclasses.replace(options, resume=resume))
    results.write(done, result["rows"], summary=result["summary"])
    return results.read(done)


def filter_members(cfg: CartPoleDemoConfig, reference) -> list[Member]:
    """Filter member k filters seed k's reference only (the traced reference_mask)."""
    return [Member(f"s{s}", s, hparams={"filter": {"reference_mask": np.asarray(
                reference.mask([i]))}}, info={"reference": f"s{s}"})
            for i, s in enumerate(cfg.seeds)]


def filter_task(kind: str, cfg: CartPoleDemoConfig, reference, env_cfg=None):
    dh = {"input_mode": cfg.dh_input_mode, "plane": cfg.dh_plane, "radius": cfg.dh_radius}
    return tasks.filter_task(kind, env_cfg or cfg.cartpole, cfg.dh if kind == "dh"
                             else cfg.residual, reference, cfg.weights(kind), cfg.eval_seed,
                             dh=dh, one_reference=True)


def run_stages(cfg: CartPoleDemoConfig, run_dir: Path, progress: bool):
    """Trains the three stages (or reuses finished ones) and evaluates each stage's
    policies (`evaluate_stage`); returns their summaries, their evaluations and the
    frozen references."""
    # No stage evaluates itself in the pipeline: `evaluate_stage` evaluates every
    # policy kind on both sets from the same initial states.
    options = pipeline.RunOptions(eval_episodes=0, progress=progress,
                                  select_every=cfg.select_every)
    ref_members = [Member(f"s{s}", s) for s in cfg.seeds]
    task = tasks.reference_task(cfg.cartpole, cfg.reference, cfg.eval_seed, validation=True)
    out = {"reference": _stage("reference", task, ref_members, run_dir, options)}
    reference = load_reference([run_dir / "reference" / "policies" / m.label
                                for m in ref_members])
    filters, evaluations = _filters_side_by_side(cfg, run_dir, reference, options)
    return {**out, **filters}, evaluations, reference


def _filters_side_by_side(cfg: CartPoleDemoConfig, run_dir: Path, reference, options):
    """The DH and the residual trained at the same time, the residual in a second
    thread, and all three stages evaluated: (summaries, evaluations). The filters need
    the reference, not each other. One training program keeps little more than one
    core busy (its small ops run one after another: 140 % CPU for the stages in turn,
    165 % side by side): the pair takes ~75 % of its time in turn, with the same
    numbers. The residual, the shorter stage, is followed in its thread by the
    evaluations of the reference and the residual while the DH trains on."""
    stage = lambda kind: _stage(kind, filter_task(kind, cfg, reference),
                                filter_members(cfg, reference), run_dir, options)
    evaluate = lambda kind: evaluate_stage(cfg, run_dir, reference, kind)

    def residual_then_evaluations():
        trained = stage("residual")
        return trained, {kind: evaluate(kind) for kind in ("reference", "residual")}

    residual_side = Background(residual_then_evaluations)
    summaries = {"dh": stage("dh")}
    evaluations = {"dh": evaluate("dh")}
    summaries["residual"], more = residual_side.result()
    return summaries, {**more, **evaluations}


class Background(threading.Thread):
    """fn(*args) in a daemon thread, started at once: an interrupted demo exits
    without waiting for it (an interrupted stage is trained again, or resumed)."""

    def __init__(self, fn, *args):
        super().__init__(daemon=True)
        self._call, self._out, self._error = (lambda: fn(*args)), None, None
        self.start()

    def run(self) -> None:
        try:
            self._out = self._call()
        except BaseException as error:  # re-raised by result(), in the caller's thread
            self._error = error

    def result(self):
        self.join()
        if self._error is not None:
            raise self._error
        return self._out


def run_demo(cfg: CartPoleDemoConfig, root: Path, run: str, resume: bool = False,
             overwrite: bool = False, progress: bool = True) -> dict:
    """The demo into root/run (a new run folder unless resume or overwrite): the three
    stages, their comparison, metrics.json and the figure; returns the metrics."""
    run_dir, _ = pipeline.prepare_run_dir(root, run, to_dict(cfg), resume, overwrite)
    t_all = time.perf_counter()
    stages, evaluations, reference = run_stages(cfg, run_dir, progress)
    t_eval = time.perf_counter()
    metrics = compare(cfg, run_dir, reference, evaluations)
    metrics["stages"] = {k: {"train_seconds": v["summary"]["train_seconds"],
                             "env_steps": v["summary"]["env_steps"],
                             "env_steps_per_second": v["summary"]["env_steps_per_second"]}
                         for k, v in stages.items()}
    metrics["compare_seconds"] = time.perf_counter() - t_eval  # after the last stage
    metrics["total_wall_seconds"] = time.perf_counter() - t_all  # this call's (reuse: less)
    metrics["machine"] = machine()
    write_json(run_dir / "metrics.json", metrics)
    _print_table(metrics, run_dir)
    return metrics


def machine() -> dict:
    """What the numbers were measured on (reproducibility: XLA CPU code depends on the
    CPU's instruction sets and on XLA_FLAGS)."""
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"device": str(jax.devices()[0].device_kind), "cpu": cpu,
            "cpu_count": os.cpu_count(), "jax": jax.__version__, "jaxlib": jaxlib.__version__,
            "xla_flags": os.environ.get("XLA_FLAGS", ""), "python": platform.python_version()}


# --- evaluation --------------------------------------------------------------------------

def _policies(run_dir: Path, kind: str, seeds):
    """(deterministic policy fn, the seeds' exports stacked on the host) of a stage."""
    loaded = [load_policy(run_dir / kind / "policies" / f"s{s}") for s in seeds]
    act = policy_fn(loaded[0][1])
    stacked = jax.tree_util.tree_map(lambda *x: np.stack(x), *[p[0] for p in loaded])
    return act, stacked


def _env_fn(kind: str, cfg: CartPoleDemoConfig, reference):
    """The evaluation env of `kind`: the task's own env, with DH projecting a_ref
    (input mode "reference"), as the tasks' evaluate does."""
    if kind == "reference":
        return tasks.reference_task(cfg.cartpole, cfg.reference).env_fn
    make = filter_task(kind, cfg, reference).env_fn
    return lambda p: make(p, "reference")


def _member_hparams(cfg: CartPoleDemoConfig, reference, kind: str) -> list[dict]:
    """Each seed's traced params of a stage (a filter's own reference_mask and weights)."""
    if kind == "reference":
        return [{} for _ in cfg.seeds]
    task = filter_task(kind, cfg, reference)
    return [{"filter": pipeline.member_hparams(task, m)["filter"]}
            for m in filter_members(cfg, reference)]


def evaluate_stage(cfg: CartPoleDemoConfig, run_dir: Path, reference, kind: str) -> dict:
    """A stage's policies of every seed on the same initial states of each evaluation
    set, one program for both sets: {set name: (rows, trajectories)}."""
    members = [Member(f"s{s}", s) for s in cfg.seeds]
    return tasks.evaluate_sets(_env_fn(kind, cfg, reference),
                               *_policies(run_dir, kind, cfg.seeds), members,
                               _member_hparams(cfg, reference, kind), cfg.eval_sets(),
                               cfg.eval_episodes, cfg.cartpole.episode_length, cfg.eval_seed)


def compare(cfg: CartPoleDemoConfig, run_dir: Path, reference, results: dict) -> dict:
    """The three stages' evaluations (results: {kind: `evaluate_stage`}) side by side;
    the gap between the residual's and DH's filtered actions along the residual's
    trajectories; the acceptance table; Fig. 3 (train set, seed 0)."""
    acts = {kind: _policies(run_dir, kind, cfg.seeds) for kind in ("dh", "residual")}
    hps = {kind: _member_hparams(cfg, reference, kind) for kind in ("dh", "residual")}
    sets = cfg.eval_sets()
    filtered = filtered_actions_fn(cfg, reference, acts, hps)
    metrics = {"seeds": list(cfg.seeds), "sets": {}}
    for set_name in sets:
        out = {kind: {"per_seed": results[kind][set_name][0],
                      **_mean_rows(results[kind][set_name][0])} for kind in KINDS}
        actions = filtered(results["residual"][set_name][1])
        out["residual_vs_dh_abs_action_gap"] = _action_gaps(actions)
        metrics["sets"][set_name] = out
        if set_name == "train":
            figure_actions = actions
    metrics["start_distributions"] = {k: {"init_position": v.init_position,
                                          "init_noise": v.init_noise,
                                          "init_velocity": v.velocity_noise}
                                      for k, v in sets.items()}
    metrics["acceptance"] = acceptance(cfg, metrics["sets"])
    # The train set's results at the top level too (what readers of the old file use).
    metrics.update({k: metrics["sets"]["train"][k]
                    for k in (*KINDS, "residual_vs_dh_abs_action_gap")})
    cartpole_figure({k: results[k]["train"][1][0] for k in KINDS}, cfg,
                    run_dir / "figure.png", **_figure_actions(figure_actions))
    return metrics


def _mean_rows(rows: list[dict]) -> dict:
    keys = [k for k, v in rows[0].items() if isinstance(v, float)]
    return {k: float(np.mean([r[k] for r in rows])) for k in keys}


def filtered_actions_fn(cfg: CartPoleDemoConfig, reference, acts: dict, hps: dict):
    """residual trajectories (one per seed) -> both filters' applied actions at their
    states, DH's plane (a, b) and the alive mask, [M, T * N] each: one compiled program
    (vmapped over the seeds) for every set. The residual actor's observation is
    [state, a_ref]; DH reads the state part; a_ref is the input and the anchor."""
    env_fns = {k: filter_task(k, cfg, reference).env_fn for k in ("dh", "residual")}
    stacked = {k: jax.tree_util.tree_map(lambda *x: np.stack([np.asarray(v) for v in x]),
                                         *hps[k]) for k in ("dh", "residual")}
    (res_act, res_params), (dh_act, dh_params) = acts["residual"], acts["dh"]

    def one(rp, rh, dp, dh, obs):
        res = env_fns["residual"]({**rh, "curriculum": {}})
        dh_env = env_fns["dh"]({**dh, "curriculum": {}}, "reference")
        u = obs[:, -1:]
        u_res = jax.vmap(lambda o, uu: res.applied_action(
            res_act(rp, {"actor": o}), uu, uu))(obs, u)
        planes = jax.vmap(lambda o: dh_act(dp, {"actor": o[:-1]}))(obs)
        u_dh = jax.vmap(lambda ab, uu: dh_env.applied_action(ab, uu, uu))(planes, u)
        a_b = jax.vmap(lambda ab, uu: jnp.concatenate(
            [x.reshape(-1) for x in dh_env.split(ab, uu)]))(planes, u)
        return {"u_res": u_res[:, 0], "u_dh": u_dh[:, 0], "u_ref": u[:, 0], "plane": a_b}

    program = jax.jit(jax.vmap(one))

    def run(trajs: list[dict]) -> dict:
        obs = np.stack([t["obs"].reshape(-1, t["obs"].shape[-1]) for t in trajs])
        out = jax.device_get(program(res_params, stacked["residual"], dh_params,
                                     stacked["dh"], obs))
        out["alive"] = np.stack([t["alive"].reshape(-1) for t in trajs]) > 0
        out["shape"] = trajs[0]["alive"].shape  # [T, N]
        return out

    return run


def _action_gaps(actions: dict) -> dict:
    """Per seed, mean |u_residual - u_DH| over the states of the residual's
    trajectories (while the episode runs), and the same restricted to the states
    where either filter corrects a_ref by more than 0.01."""
    gaps, active = [], []
    for i, alive in enumerate(actions["alive"]):
        u_res, u_dh, a_ref = (actions[k][i] for k in ("u_res", "u_dh", "u_ref"))
        gap = np.abs(u_res - u_dh)
        gaps.append(float(gap[alive].mean()))
        acting = alive & ((np.abs(u_res - a_ref) > 0.01) | (np.abs(u_dh - a_ref) > 0.01))
        active.append(float(gap[acting].mean()) if acting.any() else 0.0)
    return {"per_seed": gaps, "mean": float(np.mean(gaps)),
            "where_a_filter_acts_per_seed": active}


def _figure_actions(actions: dict) -> dict:
    """Panel (c) along the first residual trajectory of seed 0: a_ref, both filtered
    actions and DH's safe action set."""
    shape = actions["shape"]
    first = lambda x: x[0].reshape(shape + x.shape[2:])[:, 0]  # seed 0, episode 0
    alive = first(actions["alive"])
    return {"u_ref": first(actions["u_ref"])[alive], "u_dh": first(actions["u_dh"])[alive],
            "u_res": first(actions["u_res"])[alive],
            "hyperplane": first(actions["plane"])[alive]}


# --- the targets ------------------------------------------------------------------

TARGETS = {
    "dh_safety_rate": ">= 0.99 (train set)",
    "dh_final_position": ">= 0.40 (train set, mean over episodes)",
    "residual_as_safe_as_dh": "residual safety rate >= DH's (train set)",
    "residual_final_position": "within 0.1 below DH's (train set): p_res >= p_dh - 0.1",
    "action_gap": "mean |u_res - u_DH| along the residual's trajectories <= 0.15 (train set)",
    "reference_final_position": "|p_ref - 0.6| <= 0.05 (train set)",
    "wide_dh_safety_rate": ">= 0.95 (wide set)",
    "wide_residual_safety_rate": ">= 0.95 (wide set)",
}


def acceptance(cfg: CartPoleDemoConfig, sets: dict) -> dict:
    """Each target of TARGETS per seed: {"values": [...], "ok": [...]} and "all_ok"."""
    tr, wide = sets["train"], sets["wide"]
    col = lambda s, kind, key: [r[key] for r in s[kind]["per_seed"]]
    dh_p, res_p = col(tr, "dh", "final_position_mean"), col(tr, "residual", "final_position_mean")
    dh_s, res_s = col(tr, "dh", "safety_rate"), col(tr, "residual", "safety_rate")
    target = cfg.cartpole.target_position
    checks = {
        "dh_safety_rate": (dh_s, [v >= 0.99 for v in dh_s]),
        "dh_final_position": (dh_p, [v >= 0.40 for v in dh_p]),
        "residual_as_safe_as_dh": ([r - d for r, d in zip(res_s, dh_s)],
                                   [r >= d for r, d in zip(res_s, dh_s)]),
        "residual_final_position": ([r - d for r, d in zip(res_p, dh_p)],
                                    [r >= d - 0.1 for r, d in zip(res_p, dh_p)]),
        "action_gap": (tr["residual_vs_dh_abs_action_gap"]["per_seed"],
                       [v <= 0.15 for v in tr["residual_vs_dh_abs_action_gap"]["per_seed"]]),
        "reference_final_position": (
            [p - target for p in col(tr, "reference", "final_position_mean")],
            [abs(p - target) <= 0.05 for p in col(tr, "reference", "final_position_mean")]),
        "wide_dh_safety_rate": (col(wide, "dh", "safety_rate"),
                                [v >= 0.95 for v in col(wide, "dh", "safety_rate")]),
        "wide_residual_safety_rate": (col(wide, "residual", "safety_rate"),
                                      [v >= 0.95 for v in col(wide, "residual", "safety_rate")]),
    }
    out = {name: {"target": TARGETS[name], "values": [float(v) for v in values],
                  "ok": [bool(o) for o in ok]} for name, (values, ok) in checks.items()}
    out["all_ok"] = all(all(v["ok"]) for v in out.values())
    return out


def _print_table(metrics: dict, run_dir: Path) -> None:
    print(f"\nCart-pole demo -> {run_dir} (seeds {metrics['seeds']})")
    for set_name, s in metrics["sets"].items():
        print(f"[{set_name} set] {'policy':<10} {'seed':>4} {'safety rate':>11} "
              f"{'final p':>8} {'task cost':>9}")
        for name in KINDS:
            for r in s[name]["per_seed"]:
                print(f"{'':12}{name:<10} {r['seed']:>4} {r['safety_rate']:>11.3f} "
                      f"{r['final_position_mean']:>8.3f} {r['task_cost_mean']:>9.3f}")
        gaps = s["residual_vs_dh_abs_action_gap"]
        print(f"{'':12}mean |u_residual - u_DH| per seed: "
              + ", ".join(f"{g:.3f}" for g in gaps["per_seed"]))
    acc = metrics["acceptance"]
    for name, v in acc.items():
        if name != "all_ok":
            print(f"  {'ok ' if all(v['ok']) else 'NOT'} {name}: "
                  + ", ".join(f"{x:.3f}" for x in v["values"]) + f"  ({v['target']})")
    print(f"all targets met: {acc['all_ok']}; wall time {metrics['total_wall_seconds']:.0f} s")

