#!/usr/bin/env bash
# End-to-end training speed on this machine, in one run: the paper preset (2-head ego-attention,
# PPO) for STEPS env steps through avdrl-train and through the service (deploy/local/run.sh with
# its default actors, one per core, no evaluator), each with the preset's update threads and with
# one thread, so that the ratio is measured on the same machine at the same time. Prints the wall
# time (start-up included), env steps/s and the projected minutes of a 3M-step run; with --full,
# also times the whole 2-head run of the study (200k imitation steps of an expert, then 3M PPO steps)
# through the service.
#
#   deploy/bench/train_speed.sh [--steps 131072] [--preset paper] [--repeats 1] [--full]
#                               [--expert docs/reproduction/checkpoints/baseline-s0.pb] [--bin build/bin]
#
# With --repeats N every row is run N times and the median is printed. Run it on an idle machine:
# the figures are wall-clock rates.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
bin="$here/build/bin"
steps=131072
preset=paper
repeats=1
full=0
expert="$here/docs/reproduction/checkpoints/baseline-s0.pb"

usage() { sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "train_speed.sh: $*" >&2; exit 2; }
while (($#)); do
  case "$1" in
    --steps) [ $# -ge 2 ] || die "--steps needs a value"; steps=$2; shift 2 ;;
    --preset) [ $# -ge 2 ] || die "--preset needs a value"; preset=$2; shift 2 ;;
    --repeats) [ $# -ge 2 ] || die "--repeats needs a value"; repeats=$2; shift 2 ;;
    --expert) [ $# -ge 2 ] || die "--expert needs a value"; expert=$2; shift 2 ;;
    --bin) [ $# -ge 2 ] || die "--bin needs a value"; bin=$(cd "$2" && pwd) || die "no folder '$2'"; shift 2 ;;
    --full) full=1; shift ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
[[ $steps =~ ^[0-9]+$ ]] && ((steps >= 2048)) || die "--steps must be an integer >= 2048, got '$steps'"
[[ $repeats =~ ^[0-9]+$ ]] && ((repeats >= 1 && repeats <= 20)) || die "--repeats must be in [1, 20], got '$repeats'"
for b in avdrl-train avdrl-learner avdrl-actor; do
  [ -x "$bin/$b" ] || die "$bin/$b missing: run scripts/setup.sh first"
done
[ -f "$here/deploy/configs/$preset.pbtxt" ] || die "no preset '$preset' in deploy/configs"
((full == 0)) || [ -f "$expert" ] || die "--expert '$expert' does not exist"

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
threads=$(sed -n '/^ppo {/,/^}/s/^ *num_threads: *\([0-9]*\).*/\1/p' "$here/deploy/configs/$preset.pbtxt")
threads=${threads:-1}

now() { date +%s.%N; }
median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
port=6300

# One timed run: <kind: train|service> <update threads> <total steps> [extra --set ...]; prints seconds.
timed_run() {
  local kind=$1 th=$2 total=$3
  shift 3
  local dir="$work/run-$RANDOM$RANDOM"
  local sets=(--set "ppo.num_threads=$th" --set "imitation.num_threads=$th" --set "train.total_env_steps=$total" "$@")
  local t0 t1
  t0=$(now)
  if [ "$kind" = train ]; then
    "$bin/avdrl-train" --preset "$preset" "${sets[@]}" --run-dir "$dir" >"$work/last.log" 2>&1 ||
      { cat "$work/last.log" >&2; die "avdrl-train failed"; }
  else
    port=$((port + 10))
    "$here/deploy/local/run.sh" --bin "$bin" --preset "$preset" "${sets[@]}" --no-eval --port-base "$port" \
      --run-dir "$dir" >"$work/last.log" 2>&1 || { cat "$work/last.log" >&2; die "deploy/local/run.sh failed"; }
  fi
  t1=$(now)
  rm -rf "$dir"
  awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.3f\n", b - a }'
}

row() {  # <label> <kind> <threads>
  local label=$1 kind=$2 th=$3 secs=()
  for ((r = 0; r < repeats; ++r)); do secs+=("$(timed_run "$kind" "$th" "$steps")"); done
  local s
  s=$(printf '%s\n' "${secs[@]}" | median)
  awk -v l="$label" -v s="$s" -v n="$steps" 'BEGIN {
    printf "%-40s %9.2f %12.0f %14.1f\n", l, s, n / s, 3000000 / (n / s) / 60 }'
}

echo "train_speed: preset $preset, $steps env steps a run, median of $repeats, $(nproc) cores ($(date -u +%Y-%m-%dT%H:%M:%SZ))"
printf "%-40s %9s %12s %14s\n" "run" "wall s" "env steps/s" "3M steps, min"
row "avdrl-train, $threads update thread(s)" train "$threads"
row "service, $threads update thread(s)" service "$threads"
if ((threads != 1)); then
  row "avdrl-train, 1 update thread" train 1
  row "service, 1 update thread" service 1
fi
if ((full)); then
  echo "full 2-head run through the service: 200000 imitation steps of $expert, then 3000000 PPO steps"
  s=$(timed_run service "$threads" 3000000 --set "model.attention_heads=2" \
        --set "train.expert_checkpoint=$expert" --set "train.imitation_env_steps=200000")
  awk -v s="$s" 'BEGIN { printf "%-40s %9.2f   (%.2f min)\n", "service, full 2-head run", s, s / 60 }'
fi
