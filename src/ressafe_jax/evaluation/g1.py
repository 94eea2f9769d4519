"""The G1's evaluation: tracking error, falls and the filters' correction of batched
policies under the evaluation conditions, on paired episodes.

Conditions (`CONDITION_SPECS`; the order of results and tables):

  payload          payloads U(0, payload_max) kg (default 3) on the six arm links
  no_payload       none
  push_payload     payloads, and pushes of U(0, push_cap) m/s every 4 s (default 0.5,
                   the training curriculum's cap)
  push_no_payload  no payload, the same pushes

Every episode plays a motion from its first frame to its last (or to a fall). Per
policy and condition, overall and per motion (`summarize`):

  E_pos-l (mm)  per step, the mean over the 30 bodies (the root's term is 0) of each
                body's position relative to the root in that skeleton's own root
                frame, robot vs reference (`envs.g1.rewards.tracking_errors`); per
                episode the mean over its steps up to a fall; then mean and std over
                episodes, fallen ones included.
  fall rate (%) episodes that fell (or whose physics blew up)
  delta_norm    filters: per episode the mean over its steps of ||a_applied - a_ref||
  intervention  filters: the share of steps with ||a_applied - a_ref|| > threshold
  steps_mean    mean episode length in control steps (50 Hz)
  by_kick       conditions with pushes: the fall rate of the episodes that took a kick
                (alive when it landed), by the kick's direction in the robot's heading
                frame (front, left, back, right: 90-degree sectors) and speed (bins of
                KICK_SPEED_EDGES m/s); an episode's kick is its fastest (one a 7 s
                clip, at 4 s, or at evaluate's --push-interval from 3.5 s); and the
                quartiles of the seconds from the kick to the fall of those that fell
                (`seconds_to_fall`)
  fall_causes_pct  the share of falls at which each of the env's fall tests fired
                (height, tilt, anchor, contact: `envs.g1.rewards.fall_tests`; nan: a
                blow-up); several may fire at one fall

All conditions, policies (and for filters, reference checkpoints) run as one jitted
program on the same keys, so every comparison is paired. The program's batch shape
reassociates float sums on a CPU: a condition's numbers agree to the digit only with an
evaluation of the same policies and conditions.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ressafe_jax.config import ConfigError, override
from ressafe_jax.envs.g1 import G1EnvConfig, G1TrackingEnv
from ressafe_jax.envs.g1.config import PushConfig
from ressafe_jax.evaluation.rollout import masked_mean, rollout_batch
from ressafe_jax.motions.dataset import MotionSet
from ressafe_jax.robot.constants import CONTROL_DT

# Each condition: (payloads on, pushes at the cap); the order of results and tables.
CONDITION_SPECS = {"payload": (True, False), "no_payload": (False, False),
                   "push_payload": (True, True), "push_no_payload": (False, True)}

CONDITIONS = tuple(CONDITION_SPECS)

PUSH_CAP = PushConfig().vmax_limit  # m/s: the push curriculum's cap, the push conditions' speed

DELTA_THRESHOLD = 0.5  # ||a_applied - a_ref|| above which a step counts as an intervention

KICK_SPEED_EDGES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5)  # m/s; the last bin is open-ended
KICK_DIRECTIONS = ("front", "left", "back", "right")  # 90-degree sectors, front centred on 0


def pushed_conditions(conditions=CONDITIONS) -> list[str]:
    """Those of `conditions` that push (`CONDITION_SPECS`), in their order."""
    return [c for c in conditions if CONDITION_SPECS[c][1]]


def check_conditions(conditions, field: str = "--conditions") -> tuple[str, ...]:
    """The conditions as a tuple of known names, refusing others by name (in `field`)."""
    conditions = tuple(conditions)
    unknown = [c for c in conditions if c not in CONDITION_SPECS]
    if unknown or not conditions:
        raise ConfigError(f"{field}: {unknown[0] if unknown else 'none given'}: expected "
                          f"some of {', '.join(CONDITIONS)}")
    return conditions


def parse_conditions(text: str, field: str = "--conditions") -> tuple[str, ...]:
    """A comma list of condition names ("payload, no_payload"), checked by name."""
    return check_conditions((c.strip() for c in text.split(",") if c.strip()), field)


FALL_TESTS = ("height", "tilt", "anchor", "contact")  # envs.g1.config.TerminationConfig's


def parse_fall_tests(text: str, field: str = "--fall-tests") -> tuple[str, ...]:
    """A comma list of fall tests ("height, tilt"), refusing others by name (in `field`)."""
    tests = tuple(t.strip() for t in text.split(",") if t.strip())
    unknown = [t for t in tests if t not in FALL_TESTS]
    if unknown or not tests:
        raise ConfigError(f"{field}: {unknown[0] if unknown else 'none given'}: expected "
                          f"some of {', '.join(FALL_TESTS)}")
    return tests


def evaluation_overrides(fall_tests=None, push_interval=None) -> dict:
    """The env config overrides of an evaluation's own choices: exactly `fall_tests` end an
    episode (a fall, the filters' constraint violation), and the pushed conditions kick
    every `push_interval` s (the first kick then; a 7 s clip takes one kick for intervals
    from 3.5 s); None: the policy's own."""
    out = {} if fall_tests is None else {f"termination.{t}": t in fall_tests for t in FALL_TESTS}
    if push_interval is not None:
        out["push.interval"] = float(push_interval)
    return out


def condition_params(env_params: dict, payload_max: float, push_cap: float = PUSH_CAP,
                     conditions=CONDITIONS) -> dict:
    """The env's traced params of each condition, stacked [K] in the order of
    `conditions`: payload_max_mass per condition, push_vmax the cap where the condition
    pushes (else env_params' own, 0 unless given)."""
    base = {k: jnp.asarray(v, jnp.float32) for k, v in
            {"push_vmax": 0.0, **env_params, "safety_weight": 0.0, "motion_id": -1.0}.items()}
    out = {k: jnp.stack([v] * len(conditions)) for k, v in base.items()}
    specs = [CONDITION_SPECS[c] for c in conditions]
    out["payload_max_mass"] = jnp.asarray([payload_max if load else 0.0 for load, _ in specs],
                                          jnp.float32)
    out["push_vmax"] = jnp.asarray([push_cap if push else float(base["push_vmax"])
                                    for _, push in specs], jnp.float32)
    return out


def evaluation_config(env_config: G1EnvConfig) -> G1EnvConfig:
    """Full clips from frame 0, played once; the payload links randomised in every
    episode (the conditions set their mass range), whatever share of the training
    episodes carried them (randomization.payload_prob); pushes on, their speed set by
    each condition (0 in the conditions without pushes: no kick)."""
    return override(env_config, {"random_start": False, "loop": False,
                                 "randomization.payload": True,
                                 "randomization.payload_prob": 1.0, "push.enabled": True})


def _record(state) -> dict:
    zero = jnp.zeros_like(state.metrics["e_pos_l_mm"])
    return {"e_pos_l_mm": state.metrics["e_pos_l_mm"],
            "fell": jnp.maximum(state.metrics["fall"], state.metrics["nan"]),
            "payload_mass": state.metrics["payload_mass"],
            "delta_norm": state.metrics.get("filter/delta_norm", zero),
            "push_forward": state.metrics["push_forward"],
            "push_left": state.metrics["push_left"], **_step_fall_causes(state.metrics)}


def _step_fall_causes(metrics: dict) -> dict:
    """The step's fall tests as cause_<test> (the env's fall_<test>, and cause_nan for a
    physics blow-up)."""
    return {"cause_nan": metrics["nan"],
            **{f"cause_{k[len('fall_'):]}": v for k, v in metrics.items()
               if k.startswith("fall_")}}


def _statistics(traj: dict, threshold: float) -> dict:
    """Per-episode statistics [*B] of a `rollout_batch` trajectory [T, *B]."""
    alive = traj["alive"]
    return {"e_pos_l_mm": masked_mean(traj["e_pos_l_mm"], alive),
            "fell": (traj["fell"] * alive).max(0), "steps": alive.sum(0),
            "payload_mass": traj["initial"]["payload_mass"],
            "delta_norm": masked_mean(traj["delta_norm"], alive),
            "intervened": masked_mean((traj["delta_norm"] > threshold).astype(jnp.float32),
                                      alive), **_episode_kick(traj),
            **{k: (v * alive).max(0) for k, v in traj.items() if k.startswith("cause_")}}


def _episode_kick(traj: dict) -> dict:
    """Each episode's fastest kick while it was alive [*B] (forward and left, m/s; 0
    where none landed)."""
    speed = jnp.hypot(traj["push_forward"], traj["push_left"]) * traj["alive"]
    at = jnp.argmax(speed, axis=0)[None]
    pick = lambda x: jnp.take_along_axis(x * traj["alive"], at, axis=0)[0]
    return {"kick_forward": pick(traj["push_forward"]), "kick_left": pick(traj["push_left"]),
            "kick_step": at[0]}


def kick_table(fell: np.ndarray, forward: np.ndarray, left: np.ndarray,
               seconds_to_fall: np.ndarray | None = None) -> dict | None:
    """The fall rate of kicked episodes by the kick's direction and speed (`by_kick` of
    the module docstring): {"directions", "speed_edges_mps", "episodes" [4][bins],
    "fall_rate_pct" [4][bins] (NaN where no episode)}; with `seconds_to_fall` (per
    episode, from its kick to its fall), also "seconds_to_fall": the quartiles of the
    kicked episodes that fell. None when no episode took a kick."""
    speed = np.hypot(forward, left)
    kicked = speed > 0
    if not kicked.any():
        return None
    sector = np.round(np.arctan2(left, forward) / (np.pi / 2)).astype(int) % 4
    speed_bin = np.digitize(speed, KICK_SPEED_EDGES[1:])
    episodes = np.zeros((4, len(KICK_SPEED_EDGES)), int)
    falls = np.zeros_like(episodes)
    np.add.at(episodes, (sector[kicked], speed_bin[kicked]), 1)
    np.add.at(falls, (sector[kicked], speed_bin[kicked]), np.asarray(fell, int)[kicked])
    rate = np.where(episodes > 0, 100.0 * falls / np.maximum(episodes, 1), np.nan)
    table = {"directions": list(KICK_DIRECTIONS), "speed_edges_mps": list(KICK_SPEED_EDGES),
             "episodes": episodes.tolist(), "fall_rate_pct": rate.tolist()}
    felled = kicked & np.asarray(fell, bool)
    if seconds_to_fall is not None and felled.any():
        quartiles = np.percentile(np.asarray(seconds_to_fall)[felled], [25, 50, 75])
        table["seconds_to_fall"] = dict(zip(("p25", "median", "p75"), quartiles.tolist()))
    return table


def fall_causes(fell: np.ndarray, tests: dict[str, np.ndarray]) -> dict | None:
    """The share (%) of the fallen episodes in which each fall test fired at the fall
    (several may fire at once, so the shares can sum past 100); None when none fell."""
    fell = np.asarray(fell, bool)
    if not fell.any():
        return None
    return {name: 100.0 * float(np.mean(np.asarray(fired, bool)[fell]))
            for name, fired in tests.items()}


def _vmap_levels(fn, *in_axes):
    """`fn` vmapped once per batch level, the innermost (episodes) first."""
    for axes in in_axes:
        fn = jax.vmap(fn, in_axes=axes)
    return fn


def _run_episodes(reset, step, policy, num_episodes: int, horizon: int, threshold: float,
                  params, p_env: dict, key: jax.Array, *reset_args) -> dict:
    """One jitted program: `reset(p_runs, *reset_args, keys)`, the rollout with
    `step(p_runs, s, a)` and `policy(params, obs)` (all batched, see `_vmap_levels`),
    then per-episode statistics on the host, [*B, K, E].

    The innermost batch level is the runs [K x E]: every condition's episodes, run k * E
    + e playing condition k's env params (`p_env`, stacked [K]) on episode e's key. One
    level for both (not one each) keeps the trace of the env's step short: each vmap
    level traces the whole MJX step again. reset_args' last axis is the runs' too
    (`_per_run`)."""
    conditions = len(jax.tree_util.tree_leaves(p_env)[0])
    runs = jnp.tile(jnp.arange(num_episodes), conditions)  # run -> its episode

    def run(params, p_env, key, *reset_args):
        p_runs = jax.tree_util.tree_map(lambda v: jnp.repeat(v, num_episodes, axis=0), p_env)
        state0 = reset(p_runs, *reset_args, jax.random.split(key, num_episodes)[runs])
        traj = rollout_batch(lambda s, a: step(p_runs, s, a), lambda obs: policy(params, obs),
                             state0, horizon, _record)
        return _statistics(traj, threshold)

    out = jax.device_get(jax.jit(run)(params, p_env, key, *reset_args))
    return {k: _split_runs(np.asarray(v), conditions) for k, v in out.items()}


def _per_run(ids: np.ndarray, conditions: int) -> jax.Array:
    """[P, E] per-episode values (the motions) as [P, K x E], one per run."""
    return jnp.asarray(np.tile(ids, (1, conditions)))


def _split_runs(stats: np.ndarray, conditions: int) -> np.ndarray:
    """[*B, K x E] per-run statistics as [*B, K, E]."""
    return stats.reshape(stats.shape[:-1] + (conditions, stats.shape[-1] // conditions))


def _horizon(motions: MotionSet, ids: np.ndarray) -> int:
    return int(np.max(np.asarray(motions.length)[np.unique(ids)])) - 1


def episode_motions(motion_ids: list[int | None], num_episodes: int, num_motions: int):
    """[P, E] the motion of every episode: a pinned one, or i mod M."""
    return np.stack([np.full(num_episodes, m) if m is not None
                     else np.arange(num_episodes) % num_motions
                     for m in motion_ids]).astype(np.int32)


def evaluate_policies(motions: MotionSet, env_config: G1EnvConfig, apply_fn, params,
                      motion_ids: list[int | None], num_episodes: int, key: jax.Array,
                      env_params: dict[str, float], payload_max: float = 3.0,
                      push_cap: float = PUSH_CAP, conditions=CONDITIONS,
                      env_class=G1TrackingEnv, per_episode: bool = False) -> list[dict]:
    """Tracking policies: P policies (params stacked on a leading axis, one `apply_fn`)
    under each condition; one result dict per policy (see `summarize`).

    motion_ids[p]: the motion policy p plays (None: episode i plays motion i mod M).
    env_params: the env's traced params (push_vmax, ...); payload_max_mass and the
    push conditions' push_vmax are set per condition (`condition_params`). Every
    policy sees the same keys. env_class: the env (G1TrackingEnv's signature; another
    simulator: `workflows.transfer.native_env`)."""
    cfg = evaluation_config(env_config)
    ids = episode_motions(motion_ids, num_episodes, motions.num_motions)
    horizon = _horizon(motions, ids)
    env = lambda p_env: env_class(motions, cfg, p_env)
    # Batch levels, innermost first: runs [K x E] (`_run_episodes`), policies [P].
    reset = _vmap_levels(lambda p_env, m, k: env(p_env).reset_to(k, m, jnp.zeros_like(m)),
                         (0, 0, 0), (None, 0, None))
    step = _vmap_levels(lambda p_env, s, a: env(p_env).step(s, a), (0, 0, 0), (None, 0, 0))
    policy = _vmap_levels(apply_fn, (None, 0), (0, 0))

    out = _run_episodes(reset, step, policy, num_episodes, horizon, DELTA_THRESHOLD, params,
                        condition_params(env_params, payload_max, push_cap, conditions), key,
                        _per_run(ids, len(conditions)))
    return [{c: summarize({k: np.asarray(v[p, ci]) for k, v in out.items()}, ids[p],
                          per_episode)
             for ci, c in enumerate(conditions)} for p in range(len(motion_ids))]


def with_zero_policy(params):
    """`params` (stacked [P]) and one more policy whose actor weights are all 0 (its
    observation statistics those of the first, so it stays finite): a residual
    that never corrects, a hyperplane (a, b) = 0 that allows every input. Around a
    reference it is that reference alone, on the filters' own episodes (same keys),
    in the same compiled program."""
    first = jax.tree_util.tree_map(lambda x: x[:1], params)
    zero = {**first, "actor": jax.tree_util.tree_map(jnp.zeros_like, first["actor"])}
    return jax.tree_util.tree_map(lambda x, z: jnp.concatenate([x, z]), params, zero)


def evaluate_filters(make_filter, act, params, ref_indices: list[int], motions: MotionSet,
                     motion_ids: list[int | None], num_episodes: int, key: jax.Array,
                     env_params: dict, payload_max: float = 3.0,
                     threshold: float = DELTA_THRESHOLD, push_cap: float = PUSH_CAP,
                     conditions=CONDITIONS, per_episode: bool = False) -> list[list[dict]]:
    """Safety filters: P filter policies (stacked params, one `act(params, obs)`), each
    around every reference checkpoint in `ref_indices` [C], under each condition.
    make_filter(base_params) -> a filter env around `G1TrackingEnv(motions, ...)`.
    Returns results[p][c] (see `summarize`). Every (policy, reference) sees the same
    keys, so episodes are paired across filters and references."""
    ids = episode_motions(motion_ids, num_episodes, motions.num_motions)
    horizon = _horizon(motions, ids)
    reset_one = lambda p_env, r, m, k: make_filter(p_env).reset_to(
        k, ref_index=r, motion=m, frame=jnp.zeros_like(m))
    # Batch levels, innermost first: runs [K x E] (`_run_episodes`), references [C],
    # policies [P].
    reset = _vmap_levels(reset_one, (0, None, 0, 0), (None, 0, None, None),
                         (None, None, 0, None))
    step = _vmap_levels(lambda p_env, s, a: make_filter(p_env).step(s, a),
                        (0, 0, 0), (None, 0, 0), (None, 0, 0))
    policy = _vmap_levels(act, (None, 0), (None, 0), (0, 0))

    run_group = lambda refs: _run_episodes(
        reset, step, policy, num_episodes, horizon, threshold, params,
        condition_params(env_params, payload_max, push_cap, conditions), key,
        jnp.asarray(refs, jnp.int32), _per_run(ids, len(conditions)))
    out = _by_reference_groups(run_group, list(ref_indices))
    return [[{cond: summarize({k: np.asarray(v[p, c, ci]) for k, v in out.items()}, ids[p],
                              per_episode)
              for ci, cond in enumerate(conditions)} for c in range(len(ref_indices))]
            for p in range(len(motion_ids))]


CPU_REFERENCE_GROUP = 8  # checkpoints per program on a CPU (XLA:CPU segfaults on 16)


def _by_reference_groups(run_group, refs: list[int]) -> dict:
    """run_group(refs) -> {k: [P, C, ...]} over all `refs`: in one program, or on a CPU
    in programs of CPU_REFERENCE_GROUP checkpoints (the last padded with its first, so
    that one program shape serves every group). XLA:CPU crashes running the program of
    all 16 general checkpoints; the results are the same either way, since every
    (policy, reference) sees the same keys."""
    size = CPU_REFERENCE_GROUP
    if jax.default_backend() != "cpu" or len(refs) <= size:
        return run_group(refs)
    parts = []
    for i in range(0, len(refs), size):
        group = refs[i:i + size]
        out = run_group(group + [group[0]] * (size - len(group)))
        parts.append({k: v[:, :len(group)] for k, v in out.items()})
    return {k: np.concatenate([p[k] for p in parts], axis=1) for k in parts[0]}


def summarize(episodes: dict, motion_ids: np.ndarray, per_episode: bool = False) -> dict:
    """Overall and per-motion E_pos-l (mean, std), fall rate and, for filters, the
    mean correction and intervention share of one condition; with `per_episode`, each
    episode's fall, E_pos-l and correction too ("episodes_list": the transfer pairs
    episodes across simulators)."""
    def stats(mask):
        e, f = episodes["e_pos_l_mm"][mask], episodes["fell"][mask]
        return {"episodes": int(mask.sum()), "e_pos_l_mm_mean": float(e.mean()),
                "e_pos_l_mm_std": float(e.std()), "fall_rate_pct": 100.0 * float(f.mean()),
                "steps_mean": float(episodes["steps"][mask].mean()),
                "delta_norm_mean": float(episodes["delta_norm"][mask].mean()),
                "intervention_pct": 100.0 * float(episodes["intervened"][mask].mean())}
    out = stats(np.ones_like(motion_ids, bool))
    out["payload_mass_mean_kg"] = float(np.mean(episodes["payload_mass"]))
    out["per_motion"] = {int(m): stats(motion_ids == m) for m in np.unique(motion_ids)}
    out.update(_fall_details(episodes))
    if per_episode:
        out["episodes_list"] = {"fell": np.asarray(episodes["fell"], bool).tolist(),
                                "e_pos_l_mm": np.asarray(episodes["e_pos_l_mm"]).tolist(),
                                "delta_norm": np.asarray(episodes["delta_norm"]).tolist(),
                                "steps": np.asarray(episodes["steps"]).astype(int).tolist()}
    return out


def _fall_details(episodes: dict) -> dict:
    """summarize's `fall_causes_pct` (the fall tests that fired, `fall_causes`) and
    `by_kick` (`kick_table`), each where it has something to say."""
    out = {}
    causes = fall_causes(episodes["fell"], {k[len("cause_"):]: v for k, v in episodes.items()
                                            if k.startswith("cause_")})
    if causes:
        out["fall_causes_pct"] = causes
    delay = (np.asarray(episodes["steps"]) - 1 - np.asarray(episodes["kick_step"])) * CONTROL_DT
    by_kick = kick_table(episodes["fell"], episodes["kick_forward"], episodes["kick_left"],
                         delay)
    if by_kick is not None:
        out["by_kick"] = by_kick
    return out


SPLITS = ("train_motions", "held_out_motions")
SPLIT_KEYS = {"train_motions": "train", "held_out_motions": "held_out"}


def by_split(row: dict, split: dict[str, list[int]]) -> dict:
    """A result row's conditions over the train and the held-out motions of `split`
    ({"train": ids, "held_out": ids}): {"train_motions": {condition: stats}, ...}, each
    the episode-weighted mean of the row's per-motion statistics."""
    out = {}
    for name in SPLITS:
        ids = set(split[SPLIT_KEYS[name]])
        out[name] = {c: _pooled([m for k, m in row[c]["per_motion"].items() if int(k) in ids])
                     for c in CONDITIONS if c in row}
    return out


def _pooled(parts: list[dict]) -> dict:
    """Episode-weighted means of per-motion statistics (none: zero episodes)."""
    episodes = sum(p["episodes"] for p in parts)
    keys = ("fall_rate_pct", "e_pos_l_mm_mean", "delta_norm_mean", "intervention_pct")
    mean = lambda k: (sum(p[k] * p["episodes"] for p in parts) / episodes if episodes
                      else float("nan"))
    return {"episodes": episodes, **{k: mean(k) for k in keys}}


CONDITION_TITLES = {"payload": "w. payload", "no_payload": "w/o payload",
                    "push_payload": "pushed, w. payload", "push_no_payload": "pushed, w/o payload"}


def markdown_table(rows: list[tuple[str, dict]], filters: bool = False) -> str:
    """Table 1/2 layout: E_pos-l with/without payload and the fall rate of every
    condition the rows hold; for filters also the mean ||a_applied - a_ref|| with and
    without payload and the intervention share with payload."""
    present = [c for c in CONDITIONS if rows and all(c in r for _, r in rows)]
    tracked = [c for c in ("payload", "no_payload") if c in present]
    heads = [f"E_pos-l {CONDITION_TITLES[c]} (mm)" for c in tracked]
    heads += [f"falls {CONDITION_TITLES[c]} (%)" for c in present]
    if filters:
        heads += [f"mean ‖Δ‖ {CONDITION_TITLES[c]}" for c in tracked]
        heads += ["intervention w. payload (%)"] if "payload" in present else []
    lines = ["| policy | " + " | ".join(heads) + " | episodes |",
             "| --- " * (len(heads) + 2) + "|"]
    for name, r in rows:
        cells = [f"{r[c]['e_pos_l_mm_mean']:.1f} ± {r[c]['e_pos_l_mm_std']:.1f}"
                 for c in tracked]
        cells += [f"{r[c]['fall_rate_pct']:.2f}" for c in present]
        if filters:
            cells += [f"{r[c]['delta_norm_mean']:.3f}" for c in tracked]
            cells += [f"{r['payload']['intervention_pct']:.1f}"] if "payload" in present else []
        episodes = " + ".join(str(r[c]["episodes"]) for c in present)
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {episodes} |")
    return "\n".join(lines) + "\n"


def kick_markdown(rows: list[tuple[str, dict]]) -> str:
    """Per pushed condition, the rows' `by_kick` tables: the fall rate (%) and the episodes
    of each kick direction and speed bin; then the fall tests that fired and the seconds
    from the kick to the fall (`_fall_cause_markdown`)."""
    edges = KICK_SPEED_EDGES
    bins = [f"{a:g}-{b:g} m/s" for a, b in zip(edges, edges[1:])] + [f"> {edges[-1]:g} m/s"]
    out = []
    for c in pushed_conditions():
        held = [(name, r[c]["by_kick"]) for name, r in rows if "by_kick" in r.get(c, {})]
        if not held:
            continue
        out += [f"Falls after a kick, {CONDITION_TITLES[c]}: % (episodes)\n",
                "| policy | kick direction | " + " | ".join(bins) + " |",
                "| --- " * (len(bins) + 2) + "|"]
        for name, table in held:
            for d, rates, counts in zip(table["directions"], table["fall_rate_pct"],
                                        table["episodes"]):
                cells = [f"{r:.0f} ({n})" if n else "-" for r, n in zip(rates, counts)]
                out.append(f"| {name} | {d} | " + " | ".join(cells) + " |")
        out += ["", _fall_cause_markdown([(name, r[c]) for name, r in rows if c in r]), ""]
    return "\n".join(out)


def _fall_cause_markdown(rows: list[tuple[str, dict]]) -> str:
    """The fall tests that fired (% of the falls) and the seconds from the kick to the
    fall (quartiles) of each row's condition result, where it has them."""
    held = [(name, r) for name, r in rows if "fall_causes_pct" in r]
    if not held:
        return ""
    tests = list(held[0][1]["fall_causes_pct"])
    lines = ["Fall tests fired, % of the falls; seconds from the kick to the fall\n",
             "| policy | " + " | ".join(tests) + " | kick to fall (s): p25 / median / p75 |",
             "| --- " * (len(tests) + 2) + "|"]
    for name, r in held:
        delay = r.get("by_kick", {}).get("seconds_to_fall")
        when = " / ".join(f"{delay[q]:.2f}" for q in ("p25", "median", "p75")) if delay else "-"
        cells = [f"{r['fall_causes_pct'].get(t, float('nan')):.0f}" for t in tests]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {when} |")
    return "\n".join(lines) + "\n"


def table_name(row: dict) -> str:
    """A result row's name in the table: its label, and for a loaded checkpoint which one
    (several stages of one policy share a label)."""
    if row.get("step") is None:
        return row["label"]
    steps = row.get("total_env_steps") or row.get("env_steps")
    at = f"chunk {row['step']}" + (f", {steps / 1e6:.2f} M env steps" if steps else "")
    return f"{row['label']} ({at})"
