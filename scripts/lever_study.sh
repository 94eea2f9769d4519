#!/usr/bin/env bash
# The residual's reward levers (issue 50, point 3) as one vmapped program: six named
# points of the g1-residual task, one seed each, the same budget and evaluation
# episodes, so that every lever is compared on the same episodes (sweep --point).
#
#   bash scripts/lever_study.sh [extra sweep options]       # e.g. --root /tmp/runs
#
# Environment: ENVS (per member, default 2048), TIME (seconds of training, compile
# included, default 330), EPISODES (per condition, default 500), PRESET (default gpu).
# Every point but "paper" trains with payloads in half of the episodes (the static
# share 0.5 makes the share a traced parameter, env.payload_prob).
set -euo pipefail
MOTION="filter.term/base_lin_vel=0 filter.term/base_ang_vel=0"
MOTION+=" filter.term/base_lin_vel_motion=2.5 filter.term/base_ang_vel_motion=4"
python -m ressafe_jax.sweep --task g1-residual --preset "${PRESET:-gpu}" \
  --envs "${ENVS:-2048}" --steps 100000000 --time-limit "${TIME:-330}" \
  --eval-episodes "${EPISODES:-500}" --seeds 0 --stages 1 --run levers --no-progress \
  env.randomization.payload_prob=0.5 \
  --point "paper env.payload_prob=1" \
  --point "paper-share50" \
  --point "motion-share50 $MOTION" \
  --point "motion-share50-lam0.3 $MOTION filter.min_norm_weight=0.3" \
  --point "stab25-share50-lam0.3 filter.term/base_lin_vel=0.625 filter.term/base_ang_vel=1 filter.min_norm_weight=0.3" \
  --point "motion-share50-l1 $MOTION filter.min_norm_l1_weight=0.1" \
  "$@"
