#!/usr/bin/env bash
# One GPU call (<= 10 min) of reference training (single-motion, or FAMILY=general): the members train
# as one vmapped program until TIME_LIMIT seconds (compile included), are
# evaluated (EPISODES per condition) and packed into $OUT: one archive per member
# (its stage policies, its learner export and the motion clip) and run.tgz
# (results, config, training curves, per-motion figure and log).
#
#   OUT=/tmp/out RUN=gpu-a VARIANTS=baseline,baseline_star \
#       bash experiments/reference/run_gpu_single.sh
#   # go on from an earlier call's learner exports (unpacked under INIT/policies/):
#   OUT=/tmp/out RUN=gpu-b INIT=.device_in/gpu-a bash experiments/reference/run_gpu_single.sh
#   # Baseline and Baseline* continued, the safety variants started from Baseline*:
#   ... VARIANTS=all INIT=... INIT_VARIANT=safety50=baseline_star,safety100=baseline_star ...
#   # the single-motion chain (runs gpu-a -> ... -> gpu-h, experiments/RESULTS.md), next links
#   # (gpu-h's learner export, used by every INIT=...gpu-h line here, is in the git history:
#   #  git checkout a78da46 --
#   #  experiments/reference/gpu-h/policies/single-m0-baseline-s0/learner):
#   OUT=/tmp/out RUN=gpu-l INIT=experiments/reference/gpu-h VARIANTS=baseline ENVS=4096 \
#       TIME_LIMIT=400 bash experiments/reference/run_gpu_single.sh
#   OUT=/tmp/out RUN=gpu-m INIT=experiments/reference/gpu-e \
#       VARIANTS=baseline_star,safety50,safety100 bash experiments/reference/run_gpu_single.sh
#   # the general chain (FAMILY=general: all 32 motions; SEEDS are theirs; gpu-j from
#   # scratch -> gpu-k -> gpu-n -> ... -> gpu-s, from gpu-n on with motion-level failure
#   # sampling; extra arguments go to train_reference), next link:
#   OUT=/tmp/out RUN=gpu-t FAMILY=general VARIANTS=baseline SEEDS=0,1 ENVS=4096 \
#       STEPS=34000000 STAGES=2 TIME_LIMIT=430 LIMIT_S=560 INIT=experiments/reference/gpu-s \
#       bash experiments/reference/run_gpu_single.sh env.start.motions=failures
#   # general members started from the single-motion Baseline (run gpu-i):
#   ... FAMILY=general SEEDS=0,1,2,3 INIT=experiments/reference/gpu-h \
#       INIT_LABEL='general-*=single-m0-baseline-s0' ...
#   # a motion-7 policy started from a motion-0 one:
#   ... VARIANTS=baseline MOTION=7 INIT=experiments/reference/gpu-h INIT_MOTION=0 ...
set -u
OUT=${OUT:-/tmp/out}; RUN=${RUN:-gpu-single}; ROOT=${ROOT:-/tmp/ref}
VARIANTS=${VARIANTS:-baseline,baseline_star}; SEEDS=${SEEDS:-0}; MOTION=${MOTION:-0}
ENVS=${ENVS:-1024}; STEPS=${STEPS:-40000000}; STAGES=${STAGES:-4}
# LIMIT_S: the hard limit on train_reference. Past TIME_LIMIT it still evaluates: in
# run gpu-c (2 members, 2 x 1000 episodes each, one H200) start-up and evaluation
# took 84 s beside the 302 s of training; run gpu-b's LIMIT_S = TIME_LIMIT + 90 cut
# its evaluation off.
TIME_LIMIT=${TIME_LIMIT:-400}; EPISODES=${EPISODES:-1000}; LIMIT_S=${LIMIT_S:-$((TIME_LIMIT + 160))}
INIT=${INIT:-}; INIT_VARIANT=${INIT_VARIANT:-}; INIT_MOTION=${INIT_MOTION:-}
INIT_LABEL=${INIT_LABEL:-}; FAMILY=${FAMILY:-single}
mkdir -p "$OUT"
ARGS=(--preset gpu --family "$FAMILY" --variants "$VARIANTS" --seeds "$SEEDS" --motion "$MOTION"
      --envs "$ENVS" --steps "$STEPS" --stages "$STAGES" --time-limit "$TIME_LIMIT"
      --eval-episodes "$EPISODES" --member-mode vmap --root "$ROOT" --run "$RUN" --no-progress)
[ -n "$INIT" ] && ARGS+=(--init-from "$INIT")
[ -n "$INIT_VARIANT" ] && ARGS+=(--init-variant "$INIT_VARIANT")
[ -n "$INIT_MOTION" ] && ARGS+=(--init-motion "$INIT_MOTION")
[ -n "$INIT_LABEL" ] && ARGS+=(--init-label "$INIT_LABEL")
timeout "$LIMIT_S" python -m ressafe_jax.train_reference "${ARGS[@]}" "$@" >"$OUT/train.log" 2>&1
echo "[run_gpu_single] train_reference rc $?"
cd "$ROOT/$RUN" || exit 1
for d in policies/*/; do
  tar czf "$OUT/$(basename "$d").tgz" "$d"
done
cp "$OUT/train.log" . && tar czf "$OUT/run.tgz" results.json results.md training.png per_motion.png \
    config.json train.log train/metrics.jsonl 2>/dev/null
cp results.md "$OUT/" 2>/dev/null
grep -v "warp" "$OUT/train.log" | tail -n 25
ls -la "$OUT"
