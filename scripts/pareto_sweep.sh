#!/usr/bin/env bash
# Issue 50, point 4: the Pareto front at full budget, over lambda and the best lever of
# experiments/ressafe/lever-study-2-gpu-9.2M (the lambda curriculum, the stabilisation
# kernels at a quarter, half of the training episodes loaded). lambda rises from 0.07 to a
# final value in FINALS over the first RAMP env steps (a final 0.07: constant, the lever
# without the curriculum), seeds 0 and 1: 8 members of one vmapped program, 3072 envs each,
# chained over calls (--init-from the previous link: members keep their labels and the
# curriculum's clock goes on) up to STEPS env steps per member.
#
#   TIME=490 EPISODES=0 bash scripts/pareto_sweep.sh --root /tmp/runs --run pareto-l1
#   INIT=/tmp/runs/pareto-l1 TIME=450 EPISODES=0 bash scripts/pareto_sweep.sh ... --run pareto-l2
#   INIT=/tmp/runs/pareto-l2 EPISODES=1000 bash scripts/pareto_sweep.sh ... --run pareto-l3
#
# (experiments/ressafe/pareto-gpu-25M, on H200s: 22, 19 and 5 chunks; a link trains up to one
# chunk past TIME, about 45 s, and needs about a minute more for start-up and export, so TIME
# <= 490 keeps a link inside a 600 s call.)
#
# Environment: STEPS (per member, default 25,436,160: 46 chunks of 3072 envs), FINALS
# (default 0.07,0.3,1,3), RAMP (default 16.5e6), SEEDS (default 0,1), ENVS, PRESET, TIME
# (seconds of training, compile included; default: none), EPISODES (evaluation episodes
# per condition: 0 for a link that does not finish), INIT (the previous link's run folder,
# with its learners: the rest of STEPS is trained).
set -euo pipefail
STEPS=${STEPS:-25436160}
source "$(dirname "$0")/chain_link.sh"
python -m ressafe_jax.sweep --task g1-residual --preset "${PRESET:-gpu}" --envs "${ENVS:-3072}" \
  --seeds "${SEEDS:-0,1}" --steps "$REST" --stages 1 --eval-episodes "${EPISODES:-1000}" \
  --no-progress --lambda-curriculum --grid "filter.min_norm_final=${FINALS:-0.07,0.3,1,3}" \
  "${INIT_ARGS[@]}" "${TIME_ARGS[@]}" "$@" \
  env.randomization.payload_prob=0.5 filter.term/base_lin_vel=0.625 filter.term/base_ang_vel=1 \
  filter.min_norm_weight=0.07 "filter.min_norm_ramp=${RAMP:-16.5e6}"
