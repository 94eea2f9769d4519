#!/usr/bin/env bash
# The residual's reward levers (issue 50, point 3) as one vmapped program: named
# points of the g1-residual task, one seed each, the same budget and evaluation
# episodes, so that every lever is compared on the same episodes (sweep --point).
#
#   bash scripts/lever_study.sh [extra sweep options]       # e.g. --root /tmp/runs
#   STUDY=2 STEPS=9180000 bash scripts/lever_study.sh ...   # the second study
#
# Environment: STUDY (1: the six points of lever-study-gpu-9.2M; 2: the stabilisation
# kernels off and the lambda curriculum), ENVS (per member, default 2048), TIME
# (seconds of training, compile included, default 330), STEPS (env steps per member,
# default 1e8: the time limit ends it), EPISODES (per condition, default 500), PRESET
# (default gpu), OVERRIDES (more ns.key=value settings for every point). Every point but those with env.payload_prob=1 trains with payloads in
# half of the episodes (the static share 0.5 makes the share a traced parameter).
set -euo pipefail
MOTION="filter.term/base_lin_vel=0 filter.term/base_ang_vel=0"
MOTION+=" filter.term/base_lin_vel_motion=2.5 filter.term/base_ang_vel_motion=4"
STAB0="filter.term/base_lin_vel=0 filter.term/base_ang_vel=0"
STAB25="filter.term/base_lin_vel=0.625 filter.term/base_ang_vel=1"
if [ "${STUDY:-1}" = 1 ]; then
  POINTS=(--point "paper env.payload_prob=1"
          --point "paper-share50"
          --point "motion-share50 $MOTION"
          --point "motion-share50-lam0.3 $MOTION filter.min_norm_weight=0.3"
          --point "stab25-share50-lam0.3 $STAB25 filter.min_norm_weight=0.3"
          --point "motion-share50-l1 $MOTION filter.min_norm_l1_weight=0.1")
else  # survival and min-norm alone; lambda rising 0.07 -> 1 over two thirds of the run
  POINTS=(--lambda-curriculum
          --point "stab0 $STAB0 env.payload_prob=1"
          --point "stab0-share50 $STAB0"
          --point "stab0-share50-lam0.3 $STAB0 filter.min_norm_weight=0.3"
          --point "stab25-share50-lamcurr $STAB25 filter.min_norm_final=1 filter.min_norm_ramp=6e6")
fi
python -m ressafe_jax.sweep --task g1-residual --preset "${PRESET:-gpu}" \
  --envs "${ENVS:-2048}" --steps "${STEPS:-100000000}" --time-limit "${TIME:-330}" \
  --eval-episodes "${EPISODES:-500}" --seeds 0 --stages 1 --run levers --no-progress \
  env.randomization.payload_prob=0.5 ${OVERRIDES:-} "${POINTS[@]}" "$@"
