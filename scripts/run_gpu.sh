#!/usr/bin/env bash
# The GPU run behind experiments/reference/gpu/: one device call (<= 10 min) that
# trains the single-motion variants (Baseline, Baseline*, Safety 50/100) and four
# seeds of the general policy as one vmapped program, evaluates them (1000
# episodes per condition) and packs the results into $OUT.
#
#   OUT=/tmp/out bash experiments/reference/run_gpu.sh
#
# A watchdog falls back to --member-mode map (members in sequence) if the vmapped
# program shows no finished chunk after WATCH_S seconds (it hangs on XLA CPU).
set -u
OUT=${OUT:-/tmp/out}; RUN=${RUN:-gpu}; ROOT=${ROOT:-/tmp/ref}
STEPS=${STEPS:-7000000}; FALLBACK_STEPS=${FALLBACK_STEPS:-2500000}
WATCH_S=${WATCH_S:-200}; LIMIT_S=${LIMIT_S:-540}
mkdir -p "$OUT"
ARGS=(--preset gpu --family both --variants all --seeds 0 --general-variants baseline
      --general-seeds 0,1,2,3 --motion 0 --envs 1024 --stages 2 --eval-episodes 1000
      --root "$ROOT" --run "$RUN" --no-progress)
timeout "$LIMIT_S" python -m ressafe_jax.train_reference "${ARGS[@]}" --steps "$STEPS" \
    --member-mode vmap >"$OUT/train.log" 2>&1 &
PID=$!
t=0
while kill -0 "$PID" 2>/dev/null; do
  sleep 5; t=$((t + 5))
  if [ "$t" -ge "$WATCH_S" ] && [ ! -s "$ROOT/$RUN/train/metrics.jsonl" ]; then
    echo "[run_gpu] no chunk after ${t}s with vmap: member-mode map" | tee -a "$OUT/train.log"
    kill "$PID"; wait "$PID" 2>/dev/null
    timeout "$((LIMIT_S - t))" python -m ressafe_jax.train_reference "${ARGS[@]}" \
        --steps "$FALLBACK_STEPS" --member-mode map --overwrite >>"$OUT/train.log" 2>&1
    break
  fi
done
wait "$PID" 2>/dev/null
grep -v "warp" "$OUT/train.log" | tail -n 40
cd "$ROOT/$RUN" || exit 1
tar czf "$OUT/single.tgz" policies/single-* 2>/dev/null
tar czf "$OUT/general.tgz" policies/general-* 2>/dev/null
cp results.json results.md training.png config.json train/metrics.jsonl "$OUT/" 2>/dev/null
ls -la "$OUT"
