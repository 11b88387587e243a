#!/usr/bin/env bash
# End-to-end training throughput on this machine: avdrl-train, then the distributed service
# (learner + 1, 2, 4 actor processes), synchronous (max_policy_lag 0) and with lag 1, on the paper
# preset (2-head attention, PPO, 10 epochs) for STEPS environment steps each.
#   deploy/bench/service_throughput.sh [STEPS (default 65536)] [PRESET (default paper)]
# Prints env steps/s from wall time (start-up included) and the ratio to avdrl-train.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
bin="$here/build/bin"
steps=${1:-65536}
preset=${2:-paper}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# The preset's text, from the learner binary's built-in copy (to run avdrl-train on the same).
cfg="$work/base.pbtxt"
cp "$here/deploy/configs/$preset.pbtxt" "$cfg"
sed -i "s/total_env_steps: [0-9]*/total_env_steps: $steps/" "$cfg"

now() { date +%s.%N; }
rate() { awk -v s="$steps" -v a="$1" -v b="$2" 'BEGIN { printf "%.0f", s / (b - a) }'; }

t0=$(now)
"$bin/avdrl-train" --config "$cfg" --run-dir "$work/train" >/dev/null 2>&1
t1=$(now)
base=$(rate "$t0" "$t1")
printf "%-28s %10s %8s\n" "run" "steps/s" "ratio"
printf "%-28s %10s %8s\n" "avdrl-train" "$base" "1.00"

port=6100
for lag in 0 1; do
  lagcfg="$work/lag$lag.pbtxt"
  cp "$cfg" "$lagcfg"
  echo "learner { max_policy_lag: $lag progress_interval_s: 60 }" >>"$lagcfg"
  for actors in 1 2 4; do
    port=$((port + 10))
    t0=$(now)
    "$here/deploy/local/run.sh" --config "$lagcfg" --actors "$actors" --no-eval \
      --port-base "$port" --run-dir "$work/lag$lag-$actors" >/dev/null 2>&1
    t1=$(now)
    r=$(rate "$t0" "$t1")
    printf "%-28s %10s %8s\n" "service lag $lag, $actors actor(s)" "$r" \
      "$(awk -v a="$r" -v b="$base" 'BEGIN { printf "%.2f", a / b }')"
  done
done
