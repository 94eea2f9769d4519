"""Benchmarks of the G1 env (`python -m ressafe_jax.bench g1-env`, `cli/bench.py`, runs them).

g1-env: env-steps/s of the G1 tracking env (policy steps at 50 Hz = 4 MJX steps
each) with random actions and all randomisation on (payloads, dynamics, pushes
with v_max 0.5 m/s), under the trainer's stack (`wrap_for_training`: vmap,
auto-reset, time limit). Per batch size it reports the compile time (trace +
XLA compile of the whole rollout), the warm throughput (median of --repeats
timed rollouts of --steps steps, `lax.scan` inside one jit, warm-up excluded),
and the same for raw physics: `mjx.step` of the nominal model, 4 per env step,
driven by the same random actions (ctrl = default + scale * a) in the same
scan/vmap shape. `ratio` = env step time / time of 4 raw mjx.step, i.e. the
env's cost over the physics it must do (1.0 = a free env). Raw robots fall and
stay down (no reset); env robots are reset, so contact states differ a little.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import jax
import jax.numpy as jnp
from mujoco import mjx

from ressafe_jax.config import override
from ressafe_jax.envs.g1 import G1EnvConfig, G1TrackingEnv
from ressafe_jax.envs.g1.system import load_system
from ressafe_jax.envs.wrappers import wrap_for_training
from ressafe_jax.motions import load_default
from ressafe_jax.motions.dataset import standing_motions


def _motions(kind: str, home_qpos):
    if kind in ("auto", "default"):
        try:
            return load_default(), "default"
        except FileNotFoundError:
            if kind == "default":
                raise
    return standing_motions(home_qpos, num_motions=32, num_frames=500), "standing"


def _time(fn, *args, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t)
    return times


def _random_action_fn(env, num_envs: int):
    """`key -> (actions, next key)`: uniform in [-1, 1] per joint, clipped to the box."""
    low, high = env.action_bounds
    a_lo, a_hi = jnp.maximum(low, -1.0), jnp.minimum(high, 1.0)

    def random_actions(key):
        key, k_act = jax.random.split(key)
        return jax.random.uniform(k_act, (num_envs, env.action_size), minval=a_lo,
                                  maxval=a_hi), key
    return random_actions


def _bench_env_rollout(train_env, random_actions, num_envs: int, steps: int, repeats: int,
                       key_reset, key_run) -> dict:
    """Compile time and warm throughput of `steps` trainer-stack env steps in one scan."""
    def rollout(state, key):
        def body(carry, _):
            state, key = carry
            action, key = random_actions(key)
            state = train_env.step(state, action)
            return (state, key), state.done.mean()
        (state, _), dones = jax.lax.scan(body, (state, key), None, length=steps)
        return state, dones.mean()

    keys = jax.random.split(key_reset, num_envs)
    t = time.perf_counter()
    reset = jax.jit(train_env.reset).lower(keys).compile()
    reset_compile = time.perf_counter() - t
    state = jax.block_until_ready(reset(keys))
    t = time.perf_counter()
    run = jax.jit(rollout).lower(state, key_run).compile()
    compile_s = time.perf_counter() - t
    state, done_rate = jax.block_until_ready(run(state, key_run))  # warm-up
    times = _time(lambda s: run(s, key_run)[0], state, repeats=repeats)
    return {"compile_s": compile_s, "reset_compile_s": reset_compile,
            "env_steps_per_s": num_envs * steps / statistics.median(times), "rollout_s": times,
            "done_rate": float(done_rate)}


def _bench_raw_physics(system, env, substeps: int, random_actions, num_envs: int, steps: int,
                       repeats: int, key_run) -> dict:
    """The same random actions as ctrl targets on the nominal model, `substeps` mjx.step each."""
    model = system.model
    data = system.data.replace(qpos=jnp.asarray(system.home_qpos),
                               ctrl=jnp.asarray(system.mj_model.key("home").ctrl, jnp.float32))
    batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (num_envs,) + x.shape), data)
    step_batch = jax.vmap(lambda d: mjx.step(model, d))

    def physics(d, key):
        def body(carry, _):
            d, key = carry
            action, key = random_actions(key)
            d = d.replace(ctrl=env.default_pose + env.action_scale * action)
            d = jax.lax.scan(lambda x, _: (step_batch(x), None), d, None, length=substeps)[0]
            return (d, key), None
        return jax.lax.scan(body, (d, key), None, length=steps)[0][0]

    t = time.perf_counter()
    phys = jax.jit(physics).lower(batch, key_run).compile()
    raw_compile = time.perf_counter() - t
    jax.block_until_ready(phys(batch, key_run))  # warm-up
    times = _time(phys, batch, key_run, repeats=repeats)
    return {"raw_compile_s": raw_compile, "raw_rollout_s": times,
            "raw_physics_steps_per_s": num_envs * substeps * steps / statistics.median(times)}


def bench_g1_env(num_envs: int, steps: int, repeats: int, overrides: list[str],
                 motions_kind: str = "auto", raw: bool = True, seed: int = 0) -> dict:
    """One batch size: compile time and warm throughput of env and raw physics."""

    cfg = override(G1EnvConfig(), overrides) if overrides else G1EnvConfig()
    system = load_system(cfg.scene_xml)
    motions, motions_name = _motions(motions_kind, system.home_qpos)
    env = G1TrackingEnv(motions, cfg, params={"push_vmax": 0.5, "payload_max_mass": 3.0})
    train_env = wrap_for_training(env, episode_length=1000)
    random_actions = _random_action_fn(env, num_envs)
    key_reset, key_run = jax.random.split(jax.random.PRNGKey(seed))
    out = {"num_envs": num_envs, "steps": steps, "motions": motions_name,
           **_bench_env_rollout(train_env, random_actions, num_envs, steps, repeats,
                                key_reset, key_run)}
    if raw:
        out.update(_bench_raw_physics(system, env, cfg.substeps, random_actions, num_envs,
                                      steps, repeats, key_run))
        out["ratio"] = (statistics.median(out["rollout_s"])
                        / statistics.median(out["raw_rollout_s"]))
    return out


def print_table(rows: list[dict]) -> None:
    print(f"{'envs':>7} {'env-steps/s':>12} {'compile s':>10} {'raw phys/s':>12} {'ratio':>6} "
          f"{'done':>6}")
    for r in rows:
        raw = (f"{r['raw_physics_steps_per_s']:12.0f}" if "raw_physics_steps_per_s" in r
               else f"{'-':>12}")
        ratio = f"{r['ratio']:6.2f}" if "ratio" in r else f"{'-':>6}"
        print(f"{r['num_envs']:7d} {r['env_steps_per_s']:12.0f} {r['compile_s']:10.1f} {raw} "
              f"{ratio} {r['done_rate']:6.3f}")


def write(path: Path, device, overrides: list[str], rows: list[dict]) -> None:
    best = max(rows, key=lambda r: r["env_steps_per_s"])
    result = {"bench": "g1-env", "device": f"{device.platform}:{device.device_kind}",
              "jax": jax.__version__, "overrides": overrides, "rows": rows,
              "best": {"num_envs": best["num_envs"], "env_steps_per_s": best["env_steps_per_s"],
                       "compile_s": best["compile_s"]}}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(result, indent=2))
    tmp.replace(path)
