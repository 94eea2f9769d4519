#!/usr/bin/env bash
# Issue 50, point 3: the calm pull at Table 1's budget. The residual is trained on the
# paper's reward (lambda 0.07, the kernels at 2.5 and 4, unchanged), and on the steps
# where no disturbance acts (the G1's privileged info["disturbed"] is 0: no payload, no
# push within the last second) the PPO loss adds calm_pull_weight * ||mean Delta||^2, a
# pull of the actor's mean correction toward 0 (filters/residual.py; ppo/losses.py). It
# prices neither the exploration noise nor survival, so a calm episode never pays less
# for going on (the calm price's failure, experiments/ressafe/calm-price-gpu-53M). PROB of
# the training episodes carry the payloads. A grid over PULLS x SEEDS, 12288 envs a
# member, one vmapped program, chained over calls up to STEPS env steps per member
# (--init-from the previous link: members keep their labels).
#
#   TIME=490 EPISODES=0 bash scripts/pull_study.sh --root /tmp/runs --run pull-l1
#   INIT=build/pull-l1 EPISODES=1000 bash scripts/pull_study.sh --root /tmp/runs --run pull-l2
#   TIME=490 EPISODES=0 PULLS=0.3 SEEDS=1,2 bash scripts/pull_study.sh --root /tmp/runs --run seeds-l1
#   INIT=build/seeds-l1 EPISODES=0 PULLS=0.3 SEEDS=1,2 bash scripts/pull_study.sh --root /tmp/runs --run seeds-l2
#   # the full-state actor (g1-residual-minimal's default), e.g. a front over the weight:
#   PULLS=0.1,0.3,1,3 SEEDS=0,1 ENVS=3072 STEPS=25436160 TIME=480 EPISODES=0 \
#       bash scripts/pull_study.sh --root /tmp/runs --run front-l1 --actor-obs critic
#
# (experiments/ressafe/calm-pull-gpu-53M, whose README section has the evaluation; the
# third link, all three seeds to 70.8 M from their own learners through `sweep --init
# PATTERN=DIR`, is in the calm-pull-gpu-71M section, the fourth (to 84.0 M) in the
# calm-pull-gpu-84M one. A link needs the previous one's
# results.json, config.json and policies/*/learner, as
# scripts/device_run.sh brings them back; on an H100 TIME=490 reaches about 44 M env steps a
# member, on an H200 about 51 M. A link's learners travel in the next call's carry, which
# holds 64 MiB with the tree (48.5 MB) and the slimmed wheels (11 MB): a full-state member's
# learner is 3.9 MB, so a grid of several full-state members chains on one warm machine
# instead, INIT=/tmp/runs/<link> with LEARNERS=0 bash scripts/device_run.sh ...)
#
# Environment: STEPS (per member, default 53,084,160: Table 1's), PULLS (default 0.3,3),
# PROB (default 0.75), SEEDS (default 0), ENVS (default 12288), PRESET (default gpu), TIME
# (seconds of training, compile included; default none), EPISODES (evaluation episodes
# per condition: 0 for a link that does not finish), INIT (the previous link's run folder,
# with its learners), MODE (--member-mode, default auto: vmap on a GPU).
set -euo pipefail
STEPS=${STEPS:-53084160}
source "$(dirname "$0")/chain_link.sh"
python -m ressafe_jax.sweep --task g1-residual --preset "${PRESET:-gpu}" --envs "${ENVS:-12288}" \
  --seeds "${SEEDS:-0}" --steps "$REST" --stages 1 --eval-episodes "${EPISODES:-1000}" \
  --no-progress --member-mode "${MODE:-auto}" --grid "filter.calm_pull_weight=${PULLS:-0.3,3}" \
  "${INIT_ARGS[@]}" "${TIME_ARGS[@]}" "$@" env.randomization.payload_prob="${PROB:-0.75}"
