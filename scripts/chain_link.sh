# Sourced by the chained study scripts (pareto_sweep.sh, calm_study.sh, fig4_chain.sh):
# from STEPS (env steps per member in all), INIT (the previous link's run folder, or
# empty), INIT_RUN (the folder under INIT that holds results.json and policies/; default
# INIT itself) and TIME (seconds, or empty), it sets REST (the env steps this link trains),
# INIT_ARGS (--init-from ...) and TIME_ARGS (--time-limit ...), and says REST on stdout.
REST=$STEPS
INIT_ARGS=()
if [ -n "${INIT:-}" ]; then
  INIT_RUN=${INIT_RUN:-$INIT}
  done_steps=$(python -c "import json, sys; s = json.load(open(sys.argv[1]))['summary']
print(int(min(s.get('total_env_steps', s['env_steps']))))" "$INIT_RUN/results.json")
  REST=$((STEPS - done_steps))
  [ "$REST" -gt 0 ] || { echo "$(basename "$0"): $INIT_RUN already has $done_steps env steps"; exit 1; }
  INIT_ARGS=(--init-from "$INIT_RUN")
fi
TIME_ARGS=()
[ -n "${TIME:-}" ] && TIME_ARGS=(--time-limit "$TIME")
echo "[$(basename "$0" .sh)] $REST of $STEPS env steps per member"
