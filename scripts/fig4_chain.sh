#!/usr/bin/env bash
# Issue 51, point 1: one filter kind of Fig. 4 (the single- and the multi-checkpoint
# member, 12288 envs each, every 4th motion held out of training) trained in links of
# one device call each up to STEPS env steps per member, each link warm-started from
# the previous one's learners (--init-from <link>/<kind>: the members keep their labels).
# Evaluation is a separate step (the README of experiments/generalisation has it), so a
# link never runs past its call: give it its own call (both members around the 16
# checkpoints with each alone, 1000 episodes: 288 s in three conditions on an H200, more
# than a 600 s call had left after a 6-chunk link of 191 s in four).
#
#   KIND=residual TIME=480 bash scripts/fig4_chain.sh --root /tmp/runs --run fig4-r1
#   KIND=residual INIT=build/fig4-r1 bash scripts/fig4_chain.sh --root /tmp/runs --run fig4-r2
#
# Environment: KIND (residual or dh), STEPS (per member, default 50,872,320: 23 chunks),
# TIME (seconds of training, compile included; default none; training ends after the first
# chunk past it, so leave a chunk, the setup and the export below a call's limit: TIME=520
# with 2 x 12288 envs ran past an H100 call's 600 s on 2026-12-25), INIT (the previous link's
# run folder, holding <kind>/policies/*/learner), PRESET (default gpu), MODE (--member-mode,
# default auto: vmap on a GPU; a vmapped G1 chunk hangs on XLA CPU).
set -euo pipefail
KIND=${KIND:?KIND: residual or dh}
STEPS=${STEPS:-50872320}
INIT_RUN=${INIT:+$INIT/$KIND}
source "$(dirname "$0")/chain_link.sh"
python -m ressafe_jax.generalisation --kinds "$KIND" --preset "${PRESET:-gpu}" --steps "$REST" \
  --eval-episodes 0 --held-out-motions 4 --member-mode "${MODE:-auto}" --no-progress \
  "${INIT_ARGS[@]}" "${TIME_ARGS[@]}" "$@"
