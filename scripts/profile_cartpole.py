"""Where `make cartpole-demo`'s training time goes: per stage, the compile time of its
init and training chunk and its warm env-steps/s (all seeds as members of one program,
as the demo trains them), beside the same trainer on the plain cart-pole (balance at
p = 0) with the sizes of the usual JAX cart-pole PPO (purejaxrl's CartPole-v1: 4 envs x
128 steps, 4 epochs x 4 minibatches, 64-64 tanh networks) and with the demo's sizes.

    python scripts/profile_cartpole.py [--reference RUN_DIR] [key=value ...]

The filter stages run around RUN_DIR/reference/policies/s<seed> (default: the committed
experiments/cartpole/default). Overrides are the demo's (`cartpole_demo` key=value).
Warm: the fastest of 3 timed chunks after the compiling one; compile: the first chunk
less a warm one.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import numpy as np

from ressafe_jax import pipeline
from ressafe_jax.config import override
from ressafe_jax.envs.cartpole import CartPole, CartPoleConfig
from ressafe_jax.policies import load_reference
from ressafe_jax.ppo.config import PPOConfig
from ressafe_jax.ppo.runner import Runner, stack_hparams
from ressafe_jax.ppo.train import default_hparams, make_ppo
from ressafe_jax.tasks import cartpole as tasks
from ressafe_jax.tasks.base import Member, Task
from ressafe_jax.workflows import cartpole_demo as demo

USUAL = dict(num_envs=4, rollout_length=128, num_epochs=4, num_minibatches=4,
             hidden_sizes=(64, 64), activation="tanh", learning_rate=2.5e-4)


def time_runner(runner: Runner, keys, hparams, curricula) -> dict:
    """Compile and warm times of a runner's init and training chunk."""
    t = time.perf_counter()
    state = jax.block_until_ready(runner.init(keys, hparams, curricula))
    init_s = time.perf_counter() - t
    times = []
    for _ in range(4):
        t = time.perf_counter()
        state, _ = runner.chunk(state)
        jax.block_until_ready(state)
        times.append(time.perf_counter() - t)
    warm = min(times[1:])
    return {"init_s": init_s, "compile_s": times[0] - warm, "chunk_s": warm,
            "steps_per_s": runner.steps_per_chunk / warm}


def task_row(name: str, task: Task, members: list[Member]) -> dict:
    keys, hparams, curricula = pipeline.stacked_inputs(task, members, [None] * len(members))
    first = jax.tree_util.tree_map(lambda x: x[0], (hparams, curricula))
    ppo = make_ppo(task.env_fn, task.ppo, {k: v for k, v in first[0].items() if k != "ppo"},
                   task.episode_length, task.curriculum, first[1])
    row = time_runner(Runner(ppo, num_members=len(members)), keys, hparams, curricula)
    return {"name": name, "members": len(members), "cfg": task.ppo, **row}


def plain_row(name: str, cfg: PPOConfig, members: int) -> dict:
    env = CartPole(CartPoleConfig(target_position=0.0, init_noise=0.05))
    ppo = make_ppo(lambda p: env, cfg, {}, 500)
    keys = np.stack([jax.random.PRNGKey(i) for i in range(members)])
    hparams = stack_hparams([default_hparams(cfg)] * members)
    row = time_runner(Runner(ppo, num_members=members), keys, hparams, None)
    return {"name": name, "members": members, "cfg": cfg, **row}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--reference", type=Path, default=Path("experiments/cartpole/default"))
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    cfg = override(demo.CartPoleDemoConfig(), args.overrides)
    n = len(cfg.seeds)
    reference = load_reference([args.reference / "reference" / "policies" / f"s{s}"
                                for s in cfg.seeds])
    rows = [plain_row("plain cart-pole, usual PPO size", PPOConfig(**USUAL), 1),
            plain_row("plain cart-pole, usual PPO size", PPOConfig(**USUAL), n),
            plain_row("plain cart-pole, the demo's sizes", cfg.reference, n),
            task_row("reference stage", tasks.reference_task(cfg.cartpole, cfg.reference),
                     [Member(f"s{s}", s) for s in cfg.seeds])]
    for kind in ("dh", "residual"):
        rows.append(task_row(f"{kind} stage", demo.filter_task(kind, cfg, reference),
                             demo.filter_members(cfg, reference)))
    print("| program | members | envs x steps, epochs x minibatches, hidden | init s | "
          "chunk compile s | warm env-steps/s |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        c = r["cfg"]
        print(f"| {r['name']} | {r['members']} | {c.num_envs} x {c.rollout_length}, "
              f"{c.num_epochs} x {c.num_minibatches}, {c.hidden_sizes} | {r['init_s']:.1f} | "
              f"{r['compile_s']:.1f} | {r['steps_per_s']:,.0f} |")


if __name__ == "__main__":
    main()
