"""Batched balance-motion generation: sample -> IK -> frames -> checks, one jit per
(config shapes, batch size), driven by a thin host loop with oversampling.

Determinism: candidate i of seed s uses key fold_in(key(s), i); candidates are
accepted in index order and the first `num` accepted form the set, so the same
seed, config and batch size give the same motions (and, through dataset.save's
fixed zip timestamps, the same file bytes).
"""

from __future__ import annotations

import functools
import math
import time

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from ressafe_jax.config import check
from ressafe_jax.motions import dataset
from ressafe_jax.motions.checks import REASONS, clip_report, frame_metrics
from ressafe_jax.motions.config import GeneratorConfig, traced_params
from ressafe_jax.motions.costs import frame_angles, knot_term_mask
from ressafe_jax.motions.robot import Robot, full_precision, load_robot
from ressafe_jax.motions.sampling import sample_task
from ressafe_jax.motions.solver import solve
from ressafe_jax.motions.timeline import make_timeline

DEFAULT_BATCH = 1024
# Frames of the approach evaluated per vectorised step of the frame pass (memory bound on
# GPU: batch x this many kinematics at once).
FRAMES_PER_STEP = 8


def default_batch(num: int, oversample: float = 2.0) -> int:
    """Candidates per batch for `num` motions: `oversample` x num (acceptance is ~75 %, so
    usually one batch), a multiple of 8, at most DEFAULT_BATCH (on a GPU pass 4096+)."""
    b = int(math.ceil(oversample * num / 8.0)) * 8
    return max(8, min(DEFAULT_BATCH, b))


class Generator:
    """Static setup (robot, timeline, cost masks) and the pure batch function."""

    def __init__(self, config: GeneratorConfig = GeneratorConfig(), robot: Robot | None = None):
        self.config = config
        self.robot = load_robot() if robot is None else robot
        self.timeline = make_timeline(config.timing)
        self.mask = knot_term_mask(self.timeline)
        self._jitted = {}
        if config.kinematics == "mjx":  # make the mjx model before tracing (AOT needs it)
            self.robot.data0

    def params(self, config: GeneratorConfig | None = None) -> dict:
        """Traced numeric parameters (weights, ranges, thresholds, learning rates)."""
        return jax.tree.map(lambda v: jnp.asarray(v, jnp.float32),
                            traced_params(self.config if config is None else config))

    # -- pure functions ------------------------------------------------------------------

    def solve_batch(self, keys: jax.Array, p: dict):
        """Sample and solve a batch: tasks, trajectories, cost traces, cost breakdowns."""
        robot, tl, mask = self.robot, self.timeline, jnp.asarray(self.mask)
        iters = self.config.solver.iterations

        def one(key):
            task = sample_task(robot, key, p["sampling"])
            x, trace, parts = solve(robot, tl, task, p, mask, iters, impl=self.config.kinematics)
            return task, x, trace, parts
        return jax.vmap(one)(keys)

    def frames_batch(self, tasks, xs, p: dict):
        """Approach frames of a solved batch: qpos [B, nA+1, 36], metrics, checks, descriptors."""
        robot, tl = self.robot, self.timeline
        q0 = jnp.asarray(robot.q_home, jnp.float32)
        q = jax.vmap(lambda x: frame_angles(tl, q0, x))(xs)  # [B, nA+1, 29]
        q = jnp.clip(q, jnp.asarray(robot.q_lo, jnp.float32), jnp.asarray(robot.q_hi, jnp.float32))
        box = p["support_box"]

        def per_frame(qf):  # qf: [B, 29], one frame of every motion
            def one(qj, task):
                f = robot.kinematics(qj, task.support, self.config.kinematics)
                met = frame_metrics(robot, f, qj, task.support, task.target, task.pelvis_height,
                                    box)
                return robot.qpos(f, qj), met
            return jax.vmap(one)(qf, tasks)

        # frames in chunks of FRAMES_PER_STEP (padded with the last frame: lax.map would
        # otherwise compile the body a second time for the remainder)
        n = q.shape[1]
        chunk = min(FRAMES_PER_STEP, n)
        pad = -n % chunk
        qf = jnp.concatenate([q, jnp.repeat(q[:, -1:], pad, axis=1)], 1) if pad else q
        qf = jnp.swapaxes(qf, 0, 1).reshape(-1, chunk, *qf.shape[::2])
        qpos, met = jax.lax.map(jax.vmap(per_frame), qf)
        unchunk = lambda a: jnp.swapaxes(a.reshape(-1, *a.shape[2:])[:n], 0, 1)  # noqa: E731
        qpos = unchunk(qpos)
        met = jax.tree.map(unchunk, met)
        k = np.arange(tl.n_approach + 1)
        shift, single, hold = k <= tl.n_shift, k >= tl.n_shift, k == tl.n_approach
        rect = jnp.asarray(robot.sole_rect, jnp.float32)[tasks.support]
        ok, reasons, desc = jax.vmap(
            lambda m, qq, t, rc: clip_report(m, qq, tl.fps, shift, single, hold, t.pelvis_height,
                                             rc, p["reject"]))(met, q, tasks, rect)
        return qpos, ok, reasons, desc

    def batch_fn(self, batch: int):
        """jit(seed_key, start, params) -> dict of device arrays for candidates
        start .. start + batch - 1. Compiled once per batch size."""
        if batch in self._jitted:
            return self._jitted[batch]

        def run(seed_key, start, p):
            with full_precision():  # no TF32 on GPU (robot.full_precision)
                return run_body(seed_key, start, p)

        def run_body(seed_key, start, p):
            idx = start + jnp.arange(batch, dtype=jnp.int32)
            keys = jax.vmap(lambda i: jax.random.fold_in(seed_key, i))(idx)
            tasks, xs, trace, parts = self.solve_batch(keys, p)
            qpos, ok, reasons, desc = self.frames_batch(tasks, xs, p)
            out = {"qpos_approach": qpos, "ok": ok, "reasons": reasons, "index": idx,
                   "support_foot": tasks.support, "target": tasks.target,
                   "target_sampled": tasks.target_sampled,
                   "pelvis_height_target": tasks.pelvis_height,
                   "pelvis_height_sampled": tasks.pelvis_height_sampled,
                   "upper_body_target": tasks.upper_body,
                   "cost_initial": trace[:, 0], "cost_final": trace[:, -1], "cost_parts": parts,
                   "cost_trace": trace}
            out.update(desc)
            return out

        fn = jax.jit(run)
        self._jitted[batch] = fn
        return fn

    # -- host side -----------------------------------------------------------------------

    def compile(self, batch: int, seed: int = 0) -> float:
        """AOT-compiles the batch function; returns the seconds it took."""
        t0 = time.perf_counter()
        fn = self.batch_fn(batch)
        compiled = fn.lower(jax.random.key(seed), jnp.int32(0), self.params()).compile()
        self._jitted[batch] = compiled
        return time.perf_counter() - t0

    def run_batch(self, seed: int, start: int, batch: int) -> dict:
        return self.batch_fn(batch)(jax.random.key(seed), jnp.int32(start), self.params())

    def to_clips(self, qpos_approach: np.ndarray) -> np.ndarray:
        """[B, nA+1, 36] approach frames -> [B, F, 36] full clips."""
        return qpos_approach[:, self.timeline.clip_index]


# meta of a generated set (besides seed, index, phase_start): the task, the difficulty
# descriptors (checks.clip_report) and residuals
META_FIELDS = (
    "support_foot", "target", "target_sampled", "pelvis_height_target", "pelvis_height_sampled",
    "upper_body_target",
    "com_margin", "com_margin_single", "float_height", "pelvis_height", "peak_joint_speed",
    "zmp_margin", "static_torque_ratio", "torso_tilt",
    "target_error", "com_outside", "support_drift", "feet_down_error", "min_height",
    "body_height", "min_clearance", "float_lift", "cost_initial", "cost_final")


@functools.lru_cache(maxsize=8)
def get_generator(config: GeneratorConfig) -> Generator:
    """One Generator (and its compiled functions) per config."""
    return Generator(config)


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _sample_accepted(gen: Generator, num: int, seed: int, batch: int, max_candidates: int,
                     bar) -> tuple[dict, dict]:
    """Run candidate batches until `num` pass the checks (or the candidate budget runs out).

    While one batch is copied and filtered on the host the next one already runs. Returns the
    kept fields (lists of arrays) and the counts: candidates, passed, accepted, rejected
    ({reason: candidates that failed it}).
    """
    kept = {k: [] for k in META_FIELDS + ("qpos_approach", "index")}
    n_acc, n_cand, n_pass = 0, 0, 0
    rejected = np.zeros(len(REASONS), np.int64)
    pending, start = gen.run_batch(seed, 0, batch), batch
    while pending is not None:
        out, pending = pending, None
        if n_acc + batch < num and n_cand + batch < max_candidates:
            # even if every candidate of `out` passes we need more: dispatch the next batch now
            pending, start = gen.run_batch(seed, start, batch), start + batch
        host = jax.device_get(out)
        n_cand += batch
        passed = np.flatnonzero(host["ok"])
        n_pass += len(passed)
        take = passed[: num - n_acc]
        reasons = np.asarray(host["reasons"])
        rejected += ((reasons[:, None] >> np.arange(len(REASONS))) & 1).sum(0)
        for k in kept:
            kept[k].append(np.asarray(host[k])[take])
        n_acc += len(take)
        if bar is not None:
            bar.update(len(take))
            bar.set_postfix(candidates=n_cand, accept=f"{n_pass / n_cand:.0%}")
        if pending is None and n_acc < num and n_cand < max_candidates:
            pending, start = gen.run_batch(seed, start, batch), start + batch
    return kept, {"candidates": n_cand, "passed": n_pass, "accepted": n_acc,
                  "rejected": {n: int(c) for n, c in zip(REASONS, rejected)}}


def _motion_set(gen: Generator, kept: dict, num: int, seed: int) -> dataset.MotionSet:
    """The accepted candidates as a MotionSet: clips from their approach poses, with meta."""
    cat = {k: np.concatenate(v, 0) for k, v in kept.items()}
    qpos = gen.to_clips(cat.pop("qpos_approach")).astype(np.float32)
    tl = gen.timeline
    meta = {k: cat[k] for k in META_FIELDS}
    meta["support_foot"] = meta["support_foot"].astype(np.int32)
    meta["index"] = cat["index"].astype(np.int64)
    meta["seed"] = np.full(num, seed, np.int64)
    meta["phase_start"] = np.tile(tl.phase_start.astype(np.int32), (num, 1))
    return dataset.MotionSet(qpos=qpos, length=np.full(num, qpos.shape[1], np.int32), meta=meta,
                             fps=tl.fps)


def generate(num: int, seed: int = 0, config: GeneratorConfig = GeneratorConfig(),
             batch: int | None = None, progress: bool = True, stats: dict | None = None
             ) -> dataset.MotionSet:
    """Generate `num` accepted balance motions (oversampling until enough pass the checks).

    batch: candidates per compiled batch (default `default_batch(num)`); every batch is full
    (no ragged last batch), so one compile serves the whole run. Deterministic in (seed,
    config, batch). Arrays of the result are numpy (host memory; 10,000 clips are 0.5 GB).
    If `stats` is a dict, it is filled with candidates, passed (all that passed the checks),
    accepted (delivered), acceptance (passed / candidates), rejections per reason (a candidate
    can fail several), compile_s, run_s, total_s.
    """
    check(_is_int(num) and num >= 1, "num", f"must be a positive integer, got {num!r}")
    batch = default_batch(num) if batch is None else batch
    check(_is_int(batch) and batch >= 1, "batch", f"must be a positive integer, got {batch!r}")
    check(_is_int(seed) and 0 <= seed < 2 ** 32, "seed",
          f"must be an integer in [0, 2^32), got {seed!r}")
    gen = get_generator(config)
    max_candidates = int(math.ceil(config.max_candidates_factor * num)) + batch
    t0 = time.perf_counter()
    compile_s = gen.compile(batch, seed) if batch not in gen._jitted else 0.0
    bar = None
    if progress:
        bar = tqdm(total=num, unit="motion", desc="balance motions", smoothing=0.1)
    t_run = time.perf_counter()
    kept, counts = _sample_accepted(gen, num, seed, batch, max_candidates, bar)
    if bar is not None:
        bar.close()
    run_s = time.perf_counter() - t_run
    if counts["accepted"] < num:
        why = ", ".join(f"{n} {c}" for n, c in counts["rejected"].items() if c)
        raise RuntimeError(f"motions: only {counts['accepted']} of {num} motions passed the "
                           f"checks after {counts['candidates']} candidates (max_candidates_"
                           f"factor={config.max_candidates_factor}); rejected: {why}; loosen "
                           f"config.reject or raise solver.iterations")
    if stats is not None:
        stats.update(counts, acceptance=counts["passed"] / counts["candidates"],
                     compile_s=compile_s, run_s=run_s, total_s=time.perf_counter() - t0)
    return _motion_set(gen, kept, num, seed)
