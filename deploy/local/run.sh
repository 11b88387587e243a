#!/usr/bin/env bash
# One-machine launcher: a learner, N actors and (when built) an evaluator following the run.
# Ctrl-C (or SIGTERM) stops them all cleanly: the learner writes a final checkpoint.
#
#   deploy/local/run.sh [--config C.pbtxt | --preset NAME] [--total-env-steps N] [--run-dir D]
#                       [--set FIELD=VALUE]... [--seed N]
#                       [--actors N] [--envs E] [--resume] [--port-base P] [--no-eval] [--bin DIR]
#
# --set and --seed change the config as avdrl-learner's flags of the same names do (repeatable
# --set FIELD=VALUE with a RunConfig field path, e.g. --set ppo.learning_rate=1e-4).
#
# Defaults: the paper preset built into avdrl-learner (deploy/configs/paper.pbtxt: the 2-head
# attention model, PPO), run dir runs/local-<time>, 1 actor per core with the run's env copies
# split evenly, ports 5555-5557, binaries in build/bin.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)

config=""
preset="paper"
total_steps=""
run_dir=""
actors=$(nproc)
envs=0
resume=""
port_base=5555
eval=1
bin="$here/build/bin"
eval_episodes=20
extra_learner=()
overrides=()

usage() { sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; }
while (($#)); do
  case "$1" in
    --config) config=$2; preset=""; shift 2 ;;
    --preset) preset=$2; config=""; shift 2 ;;
    --total-env-steps) total_steps=$2; shift 2 ;;
    --set) overrides+=(--set "$2"); shift 2 ;;
    --seed) overrides+=(--seed "$2"); shift 2 ;;
    --run-dir) run_dir=$2; shift 2 ;;
    --actors) actors=$2; shift 2 ;;
    --envs) envs=$2; shift 2 ;;
    --resume) resume="--resume"; shift ;;
    --port-base) port_base=$2; shift 2 ;;
    --no-eval) eval=0; shift ;;
    --eval-episodes) eval_episodes=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --learner-arg) extra_learner+=("$2"); shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "run.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$run_dir" ] || run_dir="$here/runs/local-$(date +%Y%m%d-%H%M%S)"
for b in avdrl-learner avdrl-actor; do
  [ -x "$bin/$b" ] || { echo "run.sh: $bin/$b not found: build first (scripts/setup.sh)" >&2; exit 1; }
done
if [ -n "$config" ]; then
  [ -f "$config" ] || { echo "run.sh: config '$config' not found" >&2; exit 1; }
  source_args=(--config "$config")
else
  source_args=(--preset "$preset")
fi
[ -z "$total_steps" ] || source_args+=(--total-env-steps "$total_steps")
source_args+=("${overrides[@]}")
mkdir -p "$run_dir/logs"

control="tcp://127.0.0.1:$((port_base + 2))"
pids=()
cleanup() {
  trap - INT TERM EXIT
  echo "run.sh: stopping (learner writes its final checkpoint)..." >&2
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for _ in $(seq 1 100); do  # up to 10 s, then force
    alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    ((alive)) || break
    sleep 0.1
  done
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
}
trap cleanup INT TERM EXIT

"$bin/avdrl-learner" "${source_args[@]}" --run-dir "$run_dir" $resume \
  --trajectory-bind "tcp://127.0.0.1:$port_base" --weights-bind "tcp://127.0.0.1:$((port_base + 1))" \
  --control-bind "$control" "${extra_learner[@]}" &
learner=$!
pids+=("$learner")

# Wait until the learner answers on its control socket.
for _ in $(seq 1 100); do
  "$bin/avdrl-learner" status --connect "$control" --timeout-s 0.5 >/dev/null 2>&1 && break
  kill -0 "$learner" 2>/dev/null || { echo "run.sh: the learner exited; see $run_dir/learner.log" >&2; exit 1; }
  sleep 0.2
done

if [ "$envs" = 0 ]; then  # an even share of the run's env copies
  total=$("$bin/avdrl-learner" status --connect "$control" --json | sed -n 's/.*"total_envs": *\([0-9]*\).*/\1/p')
  envs=$(( ${total:-$actors} / actors ))
  ((envs > 0)) || envs=1
fi
for i in $(seq 1 "$actors"); do
  "$bin/avdrl-actor" --learner "$control" --envs "$envs" >"$run_dir/logs/actor-$i.log" 2>&1 &
  pids+=("$!")
done
if ((eval)) && [ -x "$bin/avdrl-evaluator" ]; then
  "$bin/avdrl-evaluator" run --follow "$control" --episodes "$eval_episodes" --poll-s 5 \
    --out "$run_dir/eval/curve" --quiet >"$run_dir/logs/evaluator.log" 2>&1 &
  pids+=("$!")
fi
echo "run.sh: learner pid $learner, $actors actor(s); run dir $run_dir; Ctrl-C to stop" >&2

# The learner exits by itself when training is done.
set +e
wait "$learner"
rc=$?
set -e
pids=("${pids[@]:1}")
cleanup
if ((rc == 0 && eval)) && [ -x "$bin/avdrl-evaluator" ] && [ -f "$run_dir/checkpoints/latest.pb" ]; then
  echo "run.sh: evaluating the final checkpoint on $eval_episodes fixed-seed episodes..." >&2
  "$bin/avdrl-evaluator" run --checkpoint "$run_dir/checkpoints/latest.pb" \
    --episodes "$eval_episodes" --out "$run_dir/eval/final" || rc=$?
fi
echo "run.sh: done (exit code $rc); results in $run_dir" >&2
exit "$rc"
