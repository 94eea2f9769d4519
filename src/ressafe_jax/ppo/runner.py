"""The thin host loop around the compiled `train_chunk`.

It shards the env batch over all local devices (a 1-D `jax.sharding` mesh;
parameters are replicated and the compiler averages gradients), shows a
progress bar with env-steps/s, appends metrics to `metrics.jsonl`, runs an
optional evaluation callback, and writes complete, atomic checkpoints.

With `num_members=M`, M runs (a batch of seeds and hparams) train together in
one compile for the whole grid: `jit(vmap(train_chunk))` on an accelerator,
`jit(lax.map(train_chunk))` on the CPU (`member_mode`).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P
from tqdm.auto import tqdm

from ressafe_jax.config import ConfigError
from ressafe_jax.logs import RunLog
from ressafe_jax.ppo import checkpoint
from ressafe_jax.ppo.train import PPO, TrainState


class TrainingDiverged(RuntimeError):
    """Raised when losses become non-finite; the last good checkpoint is kept."""


def make_mesh() -> Mesh:
    return Mesh(np.array(jax.devices()), ("data",))


def state_shardings(state: TrainState, mesh: Mesh, env_axis: int = 0) -> TrainState:
    """Env-batched leaves split over "data" along `env_axis`; the rest replicated."""
    spec = [None] * env_axis + ["data"]
    env_sharding = NamedSharding(mesh, P(*spec))
    replicated = NamedSharding(mesh, P())
    rep = lambda tree: jax.tree_util.tree_map(lambda _: replicated, tree)
    return TrainState(
        params=rep(state.params), opt_state=rep(state.opt_state),
        normalizer=rep(state.normalizer),
        env_state=jax.tree_util.tree_map(lambda _: env_sharding, state.env_state),
        key=replicated, update_step=replicated, env_steps=replicated,
        hparams=rep(state.hparams), curriculum=rep(state.curriculum))


def stack_hparams(hparams_list: list[dict]) -> dict:
    """Stacks per-member hparams on a leading axis for `num_members` training."""
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *hparams_list)


def _to_python(tree):
    return jax.tree_util.tree_map(lambda x: np.asarray(x).tolist(), tree)


class Runner:
    """Compiles and drives one run (or a vmapped batch of runs).

    Training (`train`'s options):
      run_dir:  where checkpoints, metrics.jsonl and TensorBoard events go (None: keep
                nothing; see `logs.RunLog`; a resumed run's file keeps each chunk once).
      member_labels: the members' names in the TensorBoard tags (default: indices).
      curriculum: the curriculum's initial state (`train.TrainState.curriculum`).
      resume:   continue from the latest checkpoint in run_dir (placed as the compiled
                chunk returns its state, so the resumed run compiles once). Without it, a
                run_dir that already holds checkpoints is an error, never overwritten; a
                finished run trains nothing and writes nothing.
      on_chunk: on_chunk(chunks_done, state, last) after every chunk (e.g. to export
                policies at chosen training stages); last: no chunk follows.
      time_limit_s: stop after the first chunk that ends this many seconds after training
                began (compile included), as if it were the last: its checkpoint is written
                and on_chunk sees last=True. For runs that must fit a fixed budget (a GPU
                call); None: run all chunks.
      init_fn:  applied to the fresh state before training (not on resume, whose
                checkpoint already holds it), e.g. `train.warm_start` from an earlier
                run's learner export.
      checkpoint_every, eval_every, eval_fn: a checkpoint every N chunks (and after the
                last); eval_fn(state) every N chunks, kept in the row's "eval".
    """

    def __init__(self, ppo: PPO, num_members: int | None = None, member_mode: str = "auto"):
        """num_members: train M runs at once (leading member axis on state and hparams).
        member_mode: how the members share the one compiled program: "vmap" (batched,
          the fast way on an accelerator), "map" (`lax.map`: one member after the
          other inside the same program), or "auto": "map" on the CPU backend, where
          (XLA CPU, jax 0.10) a vmapped G1 training chunk hangs, else "vmap".
          Both give the same numbers up to float reassociation."""
        if member_mode not in ("auto", "vmap", "map"):
            raise ConfigError(f"member_mode: must be 'auto', 'vmap' or 'map', got {member_mode!r}")
        if member_mode == "auto":
            member_mode = "map" if jax.default_backend() == "cpu" else "vmap"
        self.member_mode = member_mode
        self.ppo = ppo
        self.num_members = num_members
        self.mesh = make_mesh()
        cfg = ppo.config
        ndev = len(jax.devices())
        if cfg.num_envs % ndev:
            raise ConfigError(f"num_envs: {cfg.num_envs} is not divisible by the "
                              f"{ndev} local devices")
        init, chunk = ppo.init, ppo.train_chunk
        if num_members is not None and member_mode == "vmap":
            init, chunk = jax.vmap(init), jax.vmap(chunk)
        elif num_members is not None:
            init = lambda key, hp, cur, _f=init: jax.lax.map(lambda a: _f(*a), (key, hp, cur))
            chunk = lambda state, _f=chunk: jax.lax.map(_f, state)
        self._init = init
        self._chunk = chunk
        self._compiled_chunk = None
        self.env_axis = 0 if num_members is None else 1

    @property
    def steps_per_chunk(self) -> int:
        cfg = self.ppo.config
        return cfg.steps_per_update * cfg.updates_per_chunk * (self.num_members or 1)

    def init(self, key: jax.Array, hparams: dict, curriculum: dict | None = None) -> TrainState:
        """Initial state, placed on the mesh (curriculum: its initial values, stacked
        per member like hparams; None: no curriculum state)."""
        curriculum = {} if curriculum is None else curriculum
        abstract = jax.eval_shape(self._init, key, hparams, curriculum)
        shardings = state_shardings(abstract, self.mesh, self.env_axis)
        return jax.jit(self._init, out_shardings=shardings)(key, hparams, curriculum)

    def chunk(self, state: TrainState) -> tuple[TrainState, dict]:
        if self._compiled_chunk is None:
            shardings = state_shardings(state, self.mesh, self.env_axis)
            self._compiled_chunk = jax.jit(
                self._chunk, in_shardings=(shardings,),
                out_shardings=(shardings, NamedSharding(self.mesh, P())), donate_argnums=0)
        return self._compiled_chunk(state)

    def train(self, key: jax.Array, hparams: dict, run_dir: str | Path | None = None, *,
              curriculum: dict | None = None, num_chunks: int | None = None,
              resume: bool = False, meta: dict | None = None, checkpoint_every: int = 10,
              eval_every: int = 0, eval_fn: Callable[[TrainState], dict] | None = None,
              desc: str = "train", progress: bool = True,
              on_chunk: Callable[[int, TrainState, bool], None] | None = None,
              init_fn: Callable[[TrainState], TrainState] | None = None,
              time_limit_s: float | None = None, member_labels: Sequence[str] | None = None,
              ) -> tuple[TrainState, list[dict]]:
        """Trains until `num_chunks` chunks are done (default: `config.num_chunks`); returns
        (the last state, one metrics row per chunk trained). The options are the
        class docstring's ("Training")."""
        num_chunks = self.ppo.config.num_chunks if num_chunks is None else num_chunks
        run_dir = Path(run_dir) if run_dir is not None else None
        state, start = self._start(key, hparams, curriculum, run_dir, resume, init_fn)
        if start >= num_chunks:  # a finished run: no chunk, no log, no event file
            print(f"[{desc}] {run_dir} is finished (chunk {start} of {num_chunks}): nothing "
                  "to train", flush=True)
            return state, []
        after = dict(run_dir=run_dir, meta=meta or {}, checkpoint_every=checkpoint_every,
                     eval_every=eval_every, eval_fn=eval_fn, on_chunk=on_chunk)
        history: list[dict] = []
        log = RunLog(run_dir, start, member_labels) if run_dir is not None else None
        bar = tqdm(total=num_chunks, initial=start, desc=desc, disable=not progress,
                   unit="chunk", dynamic_ncols=True)
        t_start = time.perf_counter()
        try:
            for i in range(start, num_chunks):
                t0 = time.perf_counter()
                state, metrics = self.chunk(state)
                last = i + 1 == num_chunks or (time_limit_s is not None and
                                               time.perf_counter() - t_start >= time_limit_s)
                row = self._row(i + 1, state, jax.device_get(metrics), time.perf_counter() - t0,
                                run_dir)
                history.append(row)
                self._after_chunk(row, state, last, log, bar, **after)
                if last:
                    break
        finally:
            bar.close()
            if log is not None:
                log.close()
        return state, history

    def _after_chunk(self, row: dict, state: TrainState, last: bool, log, bar, run_dir, meta,
                     checkpoint_every, eval_every, eval_fn, on_chunk) -> None:
        """What follows a chunk: its evaluation (when due), its row logged and shown, its
        checkpoint (when due, and always after the last), then `on_chunk`."""
        chunk = row["chunk"]
        if eval_fn is not None and eval_every and (chunk % eval_every == 0 or last):
            row["eval"] = _to_python(eval_fn(state))
        self._report(row, log, bar)
        if run_dir is not None and (last or (checkpoint_every and chunk % checkpoint_every == 0)):
            checkpoint.save(run_dir, chunk, state, self.policy_params(state), meta)
        if on_chunk is not None:
            on_chunk(chunk, state, last)

    @staticmethod
    def _report(row: dict, log: RunLog | None, bar) -> None:
        """One chunk's row to metrics.jsonl and TensorBoard, and to the progress bar."""
        if log is not None:
            log.write(row)
        bar.set_postfix({"steps/s": f"{row['steps_per_second']:,.0f}",
                         "return": f"{np.mean(row['episode/return']):.2f}"}, refresh=False)
        bar.update(1)

    def _start(self, key, hparams, curriculum, run_dir: Path | None, resume: bool, init_fn):
        """(the state training starts from, chunks already done): fresh (warm-started by
        init_fn) or, with resume, the run's latest checkpoint; a run_dir holding
        checkpoints without resume is an error, never overwritten."""
        state = self.init(key, hparams, curriculum)
        if init_fn is not None and not resume:
            state = jax.device_put(init_fn(state),
                                   state_shardings(state, self.mesh, self.env_axis))
        if run_dir is None:
            return state, 0
        have = checkpoint.latest_step(run_dir)
        start = 0
        if resume:
            if have is None:
                raise checkpoint.CheckpointError(
                    f"checkpoint path: {run_dir} holds no checkpoint to resume from")
            state, _, start = checkpoint.restore_state(run_dir, state)
            # The restored arrays placed as the compiled chunk returns its state, so that
            # the resumed run compiles the chunk once, not once more for its own output.
            state = jax.device_put(state, state_shardings(state, self.mesh, self.env_axis))
            print(f"[train] resuming {run_dir} from its checkpoint at chunk {start}", flush=True)
        elif have is not None:
            raise FileExistsError(
                f"run_dir: {run_dir} already holds checkpoints (step {have}); pass "
                "resume=True (--resume) to continue it or choose a new run name")
        run_dir.mkdir(parents=True, exist_ok=True)
        return state, start

    def _row(self, chunk: int, state, metrics: dict, seconds: float, run_dir) -> dict:
        """One chunk's metrics row; a non-finite loss stops training (TrainingDiverged):
        no NaN reaches a checkpoint, and the last good one is kept."""
        if not np.all(np.isfinite(np.asarray(metrics["loss/value"]))):
            raise TrainingDiverged(
                f"non-finite loss at chunk {chunk}; last checkpoint kept in {run_dir}")
        return {"chunk": chunk, "env_steps": float(np.mean(state.env_steps)),
                "chunk_seconds": seconds, "steps_per_second": self.steps_per_chunk / seconds,
                **_to_python(metrics)}

    def policy_params(self, state: TrainState) -> dict:
        return self._per_member(self.ppo.policy_params)(state)

    def learner_state(self, state: TrainState) -> dict:
        return self._per_member(self.ppo.learner_state)(state)

    def _per_member(self, fn):
        # slicing only: vmap is safe in either member_mode
        return jax.vmap(fn) if self.num_members is not None else fn


def steps_per_second(history: list[dict], skip_first: bool = True) -> float:
    """Mean env-steps/s over chunks (the first, which compiles, skipped when possible)."""
    rows = history[1:] if skip_first and len(history) > 1 else history
    if not rows:
        return math.nan
    total_steps = sum(r["steps_per_second"] * r["chunk_seconds"] for r in rows)
    return total_steps / sum(r["chunk_seconds"] for r in rows)
