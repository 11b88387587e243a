#!/usr/bin/env bash
# --set FIELD=VALUE and --seed N on the real binaries: avdrl-train (file and preset) and
# avdrl-learner record the merged config in the run dir's config.pbtxt; bad overrides exit 1 with
# a message naming the override and write nothing.
#   overrides_cli_test.sh AVDRL_TRAIN AVDRL_LEARNER SOURCE_DIR
set -euo pipefail
TRAIN=$1
LEARNER=$2
SRC=$3
T=$(mktemp -d)
lp=""
trap '[ -z "$lp" ] || kill -KILL "$lp" 2>/dev/null || true; rm -rf "$T"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

grep -q -- "--set FIELD=VALUE" <<<"$("$TRAIN" --help)" || fail "avdrl-train --help has no --set"
grep -q -- "--seed N" <<<"$("$LEARNER" --help)" || fail "avdrl-learner --help has no --seed"

# avdrl-train from a file and from a preset: a short run, the overrides in config.pbtxt.
short=(--set train.num_envs=2 --set train.steps_per_env=128 --set train.total_env_steps=256)
"$TRAIN" --config "$SRC/deploy/configs/paper_baseline.pbtxt" --run-dir "$T/a" "${short[@]}" \
  --set ppo.learning_rate=1e-4 --set ppo.learning_rate_schedule=LR_LINEAR --set model.log_std_init=-1.5 \
  --set sim.paper_reward.weight_lateral=0.25 --seed 9 > "$T/a.log" 2>&1 || fail "avdrl-train: $(cat "$T/a.log")"
c="$T/a/config.pbtxt"
grep -q "^  learning_rate: 0.0001$" "$c" || fail "learning_rate not recorded: $(cat "$c")"
grep -q "^  learning_rate_schedule: LR_LINEAR$" "$c" || fail "schedule not recorded"
grep -q "^  log_std_init: -1.5$" "$c" || fail "log_std_init not recorded"
grep -q "^    weight_lateral: 0.25$" "$c" || fail "weight_lateral not recorded"
grep -q "^  seed: 9$" "$c" || fail "seed not recorded"
grep -q "^  num_envs: 2$" "$c" || fail "num_envs not recorded"
grep -q "with --set train.num_envs=2" "$T/a/train.log" || fail "the log does not report the overrides"
[ -f "$T/a/checkpoints/latest.pb" ] || fail "no checkpoint"
"$TRAIN" --preset paper_baseline --run-dir "$T/b" "${short[@]}" --seed 3 > "$T/b.log" 2>&1 || fail "preset: $(cat "$T/b.log")"
grep -q "^  seed: 3$" "$T/b/config.pbtxt" || fail "preset seed not recorded"

# Bad overrides: exit 1, the message names the override, no run dir is written.
expect_error() {  # message, command...
  local msg=$1
  shift
  set +e
  "$@" > "$T/err.txt" 2>&1
  local rc=$?
  set -e
  [ "$rc" -eq 1 ] || fail "exit $rc (want 1) for: $*"
  grep -qF -- "$msg" "$T/err.txt" || fail "no '$msg' in: $(cat "$T/err.txt")"
}
expect_error "--set ppo.clip_range=20: ppo.clip_range must be in (0, 10], got 20" \
  "$TRAIN" --preset paper_baseline --run-dir "$T/bad1" --set ppo.clip_range=20
expect_error "--set 'ppo.clip_rang=0.1': ppo has no field 'clip_rang'" \
  "$TRAIN" --preset paper_baseline --run-dir "$T/bad2" --set ppo.clip_rang=0.1
expect_error "'LR_COSINE' is not a valid value for ppo.learning_rate_schedule (expected one of LR_CONSTANT, LR_LINEAR)" \
  "$TRAIN" --preset paper_baseline --run-dir "$T/bad3" --set ppo.learning_rate_schedule=LR_COSINE
expect_error "--set 'model=1': model is a section" "$TRAIN" --preset paper_baseline --run-dir "$T/bad4" --set model=1
expect_error "sim.vehicles_density" "$LEARNER" --preset paper --run-dir "$T/bad5" --set sim.vehicles_density=-1
for d in bad1 bad2 bad3 bad4 bad5; do [ ! -e "$T/$d/config.pbtxt" ] || fail "$d wrote a config"; done

# avdrl-learner: the merged config in its run dir (it writes it on start; stopped at once).
port=$((20000 + RANDOM % 20000))
"$LEARNER" --preset paper --run-dir "$T/l" --set ppo.target_kl=0.02 --set train.total_env_steps=4096 --seed 4 \
  --trajectory-bind "tcp://127.0.0.1:$port" --weights-bind "tcp://127.0.0.1:$((port + 1))" \
  --control-bind "tcp://127.0.0.1:$((port + 2))" > "$T/l.log" 2>&1 &
lp=$!
for _ in $(seq 1 100); do  # up to 10 s
  [ -s "$T/l/config.pbtxt" ] && break
  kill -0 "$lp" 2>/dev/null || fail "the learner exited: $(cat "$T/l.log")"
  sleep 0.1
done
kill -TERM "$lp"
wait "$lp" || true
lp=""
grep -q "^  target_kl: 0.02$" "$T/l/config.pbtxt" || fail "learner: target_kl not recorded: $(cat "$T/l/config.pbtxt")"
grep -q "^  seed: 4$" "$T/l/config.pbtxt" || fail "learner: seed not recorded"
grep -q "^  total_env_steps: 4096$" "$T/l/config.pbtxt" || fail "learner: total_env_steps not recorded"
echo "overrides_cli_test: all checks passed"
