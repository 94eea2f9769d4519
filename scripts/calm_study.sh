#!/usr/bin/env bash
# Issue 50, point 3: the calm price at Table 1's budget. The residual pays the paper's
# reward (lambda 0.07, the stabilisation kernels at 2.5 and 4) on the steps where a
# disturbance acts (the G1's privileged info["disturbed"]: the episode carries a payload,
# or a push landed within the last second). On the other, calm steps a correction costs
# about CALM x ||Delta||^2 more, saturating at CAP (filters/residual.py: calm_price), and
# the kernels pay nothing (filter.calm_terms_scale=0). PROB of the training episodes carry
# the payloads. Seeds 0 and 1 of g1-residual's setting (12288 envs each), one vmapped
# program, chained over calls up to STEPS env steps per member (--init-from the previous
# link: members keep their labels).
#
#   TIME=440 EPISODES=0 bash scripts/calm_study.sh --root /tmp/runs --run calm-l1
#   INIT=build/calm-l1 EPISODES=1000 bash scripts/calm_study.sh --root /tmp/runs --run calm-l2
#
# (experiments/ressafe/calm-price-gpu-53M: these two links with CAP=1e9, the plain
# quadratic, which is what 78b68e5 priced without a cap.)
#
# Environment: STEPS (per member, default 53,084,160: Table 1's), CALM (default 3), CAP
# (default 0: the alive bonus; 1e9: the plain quadratic), PROB (default 0.75), SEEDS
# (default 0,1), PRESET (default gpu), TIME (seconds of training, compile included;
# default none), EPISODES (evaluation episodes per condition: 0 for a link that does not
# finish), INIT (the previous link's run folder, with its learners), MODE (--member-mode,
# default auto: vmap on a GPU).
set -euo pipefail
STEPS=${STEPS:-53084160}
source "$(dirname "$0")/chain_link.sh"
python -m ressafe_jax.train_g1 --preset "${PRESET:-gpu}" --seeds "${SEEDS:-0,1}" --steps "$REST" \
  --stages 1 --eval-episodes "${EPISODES:-1000}" --no-progress --member-mode "${MODE:-auto}" \
  "${INIT_ARGS[@]}" "${TIME_ARGS[@]}" "$@" \
  env.randomization.payload_prob="${PROB:-0.75}" filter.min_norm_calm_weight="${CALM:-3}" \
  filter.calm_terms_scale=0 filter.calm_price_cap="${CAP:-0}"
