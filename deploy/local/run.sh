#!/usr/bin/env bash
# One-machine launcher: a learner, N actors and an evaluator following the run (its curve), then
# an evaluation of the final checkpoint; everything in one run folder with an index.html.
# `deploy/local/run.sh --help` lists the flags; docs/deployment.md, "One machine", the behaviour.
set -uo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
self=$0

usage() {
  cat <<EOF
Usage: $self [options]

Trains on this machine: one avdrl-learner, N avdrl-actor processes and an avdrl-evaluator that
follows the run (an evaluation curve over the checkpoints), then evaluates the final checkpoint
on fixed-seed episodes. Everything lands in the run folder; its index.html links the results.

Config (default: --preset paper, the 2-head ego-attention model with PPO):
  --config FILE         a RunConfig in protobuf text format (e.g. deploy/configs/paper.pbtxt)
  --preset NAME         a RunConfig built into avdrl-learner: paper, paper_baseline, paper_sb3,
                        paper_sb3_baseline (deploy/configs/NAME.pbtxt)
  --total-env-steps N   train.total_env_steps: the PPO env steps to train for
  --set FIELD=VALUE     set a RunConfig field, a protobuf field path (repeatable), e.g.
                        --set ppo.learning_rate=1e-4 --set sim.paper_reward.weight_lateral=0.3
  --seed N              train.seed (applied after the --set overrides)
  --learner-arg ARG     pass ARG on to avdrl-learner as it is (repeatable), e.g.
                        --learner-arg --metrics-bind=127.0.0.1:9100

Run folder:
  --run-dir DIR         the run folder (default: a new RUNS/local-<YYYYmmdd-HHMMSS>)
  --resume              continue the run in --run-dir from its last checkpoint; without
                        --run-dir, the newest RUNS/local-* folder that has a checkpoint
  --runs-root DIR       RUNS: where new run folders go and --resume looks (default: $here/runs)

Processes:
  --actors N            actor processes (default: one per core, $(nproc) here)
  --envs E              env copies per actor (default: the run's train.num_envs split evenly)
  --port-base P         the learner listens on 127.0.0.1 ports P (trajectories), P+1 (weights)
                        and P+2 (control) (default 5555); run.sh refuses ports in use
  --bin DIR             the binaries (default: $here/build/bin)

Evaluation:
  --eval-episodes N     episodes of each evaluation, episode k with seed k (default 20)
  --no-eval             no evaluator: neither the curve nor the final evaluation

  -h, --help            this text

Ctrl-C (or SIGTERM) stops every process, the learner after writing a final checkpoint, and prints
the command that resumes the run. Logs are appended to on --resume, after a separator line.

The run folder:
  index.html            links everything below
  config.pbtxt, checkpoints/, metrics.csv, learner.log     the learner's
  eval/curve/           the follower: curve.csv, index.html, one v<VERSION>/ per checkpoint
  eval/v<VERSION>/      the full evaluation of the final checkpoint of each (resumed) run
  logs/                 run.log (this script), actor-<K>.log, evaluator.log, final-eval.log
EOF
}

die() { echo "run.sh: $*" >&2; exit 2; }
need_value() { (($2 >= 2)) || die "$1 needs a value (see --help)"; }
need_int() { [[ $2 =~ ^[0-9]+$ ]] || die "$1 needs a whole number, got '$2'"; }

config=""
preset="paper"
total_steps=""
run_dir=""
runs_root="$here/runs"
actors=$(nproc)
envs=0
resume=0
port_base=5555
eval=1
bin="$here/build/bin"
eval_episodes=20
extra_learner=()
overrides=()
pass_on=()  # every argument but --resume, --run-dir and --runs-root: for the resume command
while (($#)); do
  case "$1" in
    --config) need_value "$1" $#; config=$2; preset="" ;;
    --preset) need_value "$1" $#; preset=$2; config="" ;;
    --total-env-steps) need_value "$1" $#; need_int "$1" "$2"; total_steps=$2 ;;
    --set) need_value "$1" $#; overrides+=(--set "$2") ;;
    --seed) need_value "$1" $#; need_int "$1" "$2"; overrides+=(--seed "$2") ;;
    --learner-arg) need_value "$1" $#; extra_learner+=("$2") ;;
    --run-dir) need_value "$1" $#; run_dir=$2; shift 2; continue ;;
    --runs-root) need_value "$1" $#; runs_root=$2; shift 2; continue ;;
    --resume) resume=1; shift; continue ;;
    --actors) need_value "$1" $#; need_int "$1" "$2"; actors=$2 ;;
    --envs) need_value "$1" $#; need_int "$1" "$2"; envs=$2 ;;
    --port-base) need_value "$1" $#; need_int "$1" "$2"; port_base=$2 ;;
    --bin) need_value "$1" $#; bin=$2 ;;
    --eval-episodes) need_value "$1" $#; need_int "$1" "$2"; eval_episodes=$2 ;;
    --no-eval) eval=0; pass_on+=("$1"); shift; continue ;;
    -h|--help) usage; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  pass_on+=("$1" "$2")
  shift 2
done
((actors >= 1)) || die "--actors must be at least 1"
((eval_episodes >= 1)) || die "--eval-episodes must be at least 1"
((port_base >= 1 && port_base + 2 <= 65535)) || die "--port-base must be in [1, 65533]"
for b in avdrl-learner avdrl-actor; do
  [ -x "$bin/$b" ] || { echo "run.sh: $bin/$b not found: build first (scripts/setup.sh)" >&2; exit 1; }
done
if ((eval)) && [ ! -x "$bin/avdrl-evaluator" ]; then
  echo "run.sh: warning: $bin/avdrl-evaluator not found: no evaluation (build it, or pass --no-eval)" >&2
  eval=0
fi
if [ -n "$config" ]; then
  [ -f "$config" ] || { echo "run.sh: config '$config' not found" >&2; exit 1; }
  source_args=(--config "$config")
else
  source_args=(--preset "$preset")
fi
[ -z "$total_steps" ] || source_args+=(--total-env-steps "$total_steps")
source_args+=("${overrides[@]}")

# --- Ports: refuse ones in use, naming the learner that answers there ------------------------------
# (AVDRL_RUN_SH_SKIP_PORT_CHECK=1 leaves this check out, so that tests reach the one after the start.)
control="tcp://127.0.0.1:$((port_base + 2))"
status_json() { "$bin/avdrl-learner" status --connect "$control" --json --timeout-s "$1" 2>/dev/null; }
json_string() { sed -n "s/^ *\"$1\": *\"\(.*\)\",\{0,1\} *$/\1/p" | head -n 1; }
json_number() { sed -n "s/^ *\"$1\": *\"\{0,1\}\([0-9]*\)\"\{0,1\},\{0,1\} *$/\1/p" | head -n 1; }
port_in_use() { timeout 2 bash -c "exec 3<>/dev/tcp/127.0.0.1/$1" 2>/dev/null; }
for p in "$port_base" $((port_base + 1)) $((port_base + 2)); do
  [ "${AVDRL_RUN_SH_SKIP_PORT_CHECK:-0}" = 1 ] && break
  port_in_use "$p" || continue
  if st=$(status_json 2); then
    their=$(json_string run_dir <<<"$st")
    echo "run.sh: error: a learner already answers on $control (run dir ${their:-unknown}); stop it, or give this run other ports with --port-base P (this run: P = $port_base; e.g. --port-base $((port_base + 10)))" >&2
    exit 1
  fi
  echo "run.sh: error: port $p on 127.0.0.1 is in use by another program; give this run other ports with --port-base P (P, P+1 and P+2 must be free; e.g. --port-base $((port_base + 10)))" >&2
  exit 1
done

# --- The run folder -------------------------------------------------------------------------------
if [ -z "$run_dir" ] && ((resume)); then
  for d in "$runs_root"/local-*; do  # glob order is name order, and the names are times
    [ -f "$d/checkpoints/latest.pb" ] && run_dir=$d
  done
  [ -n "$run_dir" ] || {
    echo "run.sh: --resume: no run to resume under $runs_root (no local-*/checkpoints/latest.pb); pass --run-dir DIR" >&2
    exit 1
  }
  echo "run.sh: --resume: the newest run folder with a checkpoint is $run_dir (pass --run-dir to choose another)" >&2
elif [ -z "$run_dir" ]; then
  run_dir="$runs_root/local-$(date +%Y%m%d-%H%M%S)"
  k=2
  base=$run_dir
  while [ -e "$run_dir" ]; do run_dir="$base-$k"; k=$((k + 1)); done
fi
run_dir=$(realpath -m -- "$run_dir")
if ((resume)) && [ ! -f "$run_dir/checkpoints/latest.pb" ]; then
  echo "run.sh: --resume: $run_dir has no checkpoint (checkpoints/latest.pb) to resume; leave out --resume to start a run there" >&2
  exit 1
fi
if ((!resume)) && [ -f "$run_dir/checkpoints/latest.pb" ]; then
  echo "run.sh: $run_dir already holds a run; continue it with --resume --run-dir $run_dir, or choose another --run-dir" >&2
  exit 1
fi
mkdir -p "$run_dir/logs" || exit 1

resume_command() {
  printf '%q' "$self"
  printf ' %q' "${pass_on[@]}" --resume --run-dir "$run_dir"
}
stamp=$(date '+%Y-%m-%d %H:%M:%S')
# Starts a log the way every run.sh run does, so that a resumed run appends after a separator.
log_start() {
  [ -s "$1" ] && echo "" >>"$1"
  echo "======== $stamp: $(printf '%q' "$self")$(printf ' %q' "${pass_on[@]}")$( ((resume)) && echo " --resume") --run-dir $run_dir ========" >>"$1"
}
log_start "$run_dir/logs/run.log"
say() {
  echo "run.sh: $*" >&2
  echo "[$(date +%H:%M:%S)] $*" >>"$run_dir/logs/run.log"
}

# --- Helpers --------------------------------------------------------------------------------------
final_version() {  # the newest numbered checkpoint (latest.pb is a copy of it)
  ls "$run_dir/checkpoints" 2>/dev/null | sed -n 's/^ckpt-0*\([0-9][0-9]*\)\.pb$/\1/p' | sort -n | tail -n 1
}
metrics_last() {  # the last metrics.csv row's value of column $1
  [ -f "$run_dir/metrics.csv" ] || return 0
  awk -F, -v c="$1" 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == c) k = i; next }
                     k && $1 != "policy_version" { v = $k } END { if (k) printf "%s", v }' "$run_dir/metrics.csv"
}
resumed_at=$(final_version)
html() { sed -e 's/&/\&amp;/g' -e 's/</\&lt;/g' -e 's/>/\&gt;/g' -e 's/"/\&quot;/g' <<<"$*"; }

learner=""
actor_pids=()
follower=""
state="starting"  # for index.html: starting, training, failed, stopped, interrupted, done
# Stops the given processes: SIGTERM, up to `grace` seconds, then SIGKILL.
stop_pids() {
  local grace=$1
  shift
  local p alive
  for p in "$@"; do kill -TERM "$p" 2>/dev/null; done
  for _ in $(seq 1 $((grace * 10))); do
    alive=0
    for p in "$@"; do kill -0 "$p" 2>/dev/null && alive=1; done
    ((alive)) || break
    sleep 0.1
  done
  for p in "$@"; do kill -KILL "$p" 2>/dev/null; done
  for p in "$@"; do wait "$p" 2>/dev/null; done
}
running() { local p; for p in "$@"; do kill -0 "$p" 2>/dev/null && echo "$p"; done; }
wait_exit() {  # wait_exit SECONDS PID...: until they have exited by themselves, at most SECONDS
  local limit=$1
  shift
  for _ in $(seq 1 $((limit * 10))); do
    [ -n "$(running "$@")" ] || return 0
    sleep 0.1
  done
}

write_index() {
  local out="$run_dir/index.html" v title
  v=$(final_version)
  title="avdrl run $(basename "$run_dir")"
  link() {  # link PATH TEXT: an item when PATH exists in the run folder
    [ -e "$run_dir/$1" ] && echo "<li><a href=\"$(html "$1")\">$(html "$2")</a></li>"
  }
  {
    echo "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>$(html "$title")</title>"
    echo "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto}td{padding:0 1em 0 0}pre{background:#f4f4f4;padding:.5em}</style></head><body>"
    echo "<h1>$(html "$title")</h1><table>"
    echo "<tr><td>run folder</td><td>$(html "$run_dir")</td></tr>"
    echo "<tr><td>state</td><td>$(html "$state")</td></tr>"
    [ -n "$v" ] && echo "<tr><td>last checkpoint</td><td>version $(html "$v")</td></tr>"
    local steps ret
    steps=$(metrics_last env_steps)
    ret=$(metrics_last ep_return_mean100)
    [ -n "$steps" ] && echo "<tr><td>PPO env steps</td><td>$(html "$steps")</td></tr>"
    [ -n "$ret" ] && echo "<tr><td>training return (mean of the last 100 episodes)</td><td>$(html "$ret")</td></tr>"
    [ -n "$v" ] && echo "<tr><td>resume with</td><td><code>$(html "$(resume_command)")</code></td></tr>"
    echo "</table>"
    if [ -n "$v" ] && [ -f "$run_dir/eval/v$v/index.html" ]; then
      echo "<h2>Final evaluation (checkpoint version $(html "$v"))</h2><ul>"
      link "eval/v$v/index.html" "report: driving metrics, attention, lane changes"
      link "eval/v$v/summary.json" "summary.json"
      echo "</ul>"
      [ -f "$run_dir/eval/v$v/summary.txt" ] && echo "<pre>$(html "$(cat "$run_dir/eval/v$v/summary.txt")")</pre>"
    fi
    echo "<h2>Evaluations</h2><ul>"
    link eval/curve/index.html "evaluation curve: every checkpoint the follower evaluated"
    link eval/curve/curve.csv "curve.csv"
    local d
    for d in $(ls "$run_dir/eval" 2>/dev/null | sed -n 's/^v\([0-9][0-9]*\)$/\1/p' | sort -n); do
      link "eval/v$d/index.html" "full evaluation of checkpoint version $d"
    done
    link eval/final/index.html "eval/final (the layout of older versions of run.sh)"
    echo "</ul><h2>Training</h2><ul>"
    link metrics.csv "metrics.csv: one row per update"
    link config.pbtxt "config.pbtxt: the run's config"
    link checkpoints "checkpoints/"
    echo "</ul><h2>Logs</h2><ul>"
    link learner.log "learner.log"
    local f
    for f in $(ls "$run_dir/logs" 2>/dev/null); do link "logs/$f" "logs/$f"; done
    echo "</ul></body></html>"
  } >"$out.tmp" && mv -f "$out.tmp" "$out"
}

finish() {  # finish EXIT_CODE MESSAGE: index.html, then the last line names it
  write_index
  say "$2; report: $run_dir/index.html"
  exit "$1"
}

on_signal() {
  trap 'echo "run.sh: still stopping..." >&2' INT TERM  # a second Ctrl-C does not cut the stop short
  state="interrupted"
  say "interrupted: stopping (the learner writes a final checkpoint)..."
  local live
  live=$(running $follower "${actor_pids[@]}")
  # shellcheck disable=SC2086
  [ -n "$live" ] && kill -TERM $live 2>/dev/null
  [ -n "$learner" ] && stop_pids 60 "$learner"
  # shellcheck disable=SC2086
  [ -n "$live" ] && stop_pids 10 $live
  local v
  v=$(final_version)
  if [ -n "$v" ]; then
    say "stopped at checkpoint version $v ($run_dir/checkpoints); to resume: $(resume_command)"
  else
    say "stopped before the first checkpoint: nothing to resume; start again with: $(printf '%q' "$self")$(printf ' %q' "${pass_on[@]}")"
  fi
  finish 130 "stopped"
}
trap on_signal INT TERM
trap 'trap - EXIT; for p in $learner $follower ${actor_pids[*]}; do kill -TERM "$p" 2>/dev/null; done' EXIT

# --- The learner ----------------------------------------------------------------------------------
((resume)) && say "resuming $run_dir" || say "new run in $run_dir"
"$bin/avdrl-learner" "${source_args[@]}" --run-dir "$run_dir" $( ((resume)) && echo --resume) \
  --trajectory-bind "tcp://127.0.0.1:$port_base" --weights-bind "tcp://127.0.0.1:$((port_base + 1))" \
  --control-bind "$control" "${extra_learner[@]}" &
learner=$!

# Wait until the learner answers on its control socket (up to about a minute), and check that it
# is this run's: another process may hold the ports by now.
answered=0
learner_rc=""
for _ in $(seq 1 120); do
  # (The first status a learner serves may come before it filled in its run dir: ask again.)
  if st=$(status_json 0.5) && [ -n "$(json_string run_dir <<<"$st")" ]; then answered=1; break; fi
  if ! kill -0 "$learner" 2>/dev/null; then
    wait "$learner"
    learner_rc=$?
    break
  fi
  sleep 0.2
done
if ((answered)); then
  their=$(json_string run_dir <<<"$st")
  if [ "$(realpath -m -- "${their:-?}")" != "$run_dir" ]; then
    stop_pids 10 "$learner"
    learner=""
    state="failed"
    finish 1 "error: the learner answering on $control is another run's (run dir ${their:-unknown}), not this one's; give this run other ports with --port-base P (e.g. --port-base $((port_base + 10)))"
  fi
elif [ -z "$learner_rc" ]; then
  stop_pids 10 "$learner"
  learner=""
  state="failed"
  finish 1 "error: the learner did not answer on $control within a minute; stopped it (see $run_dir/learner.log)"
elif ((learner_rc != 0)); then
  learner=""
  state="failed"
  hint=""
  if [ -f "$run_dir/learner.log" ]; then
    grep -qi "address already in use" "$run_dir/learner.log" &&
      hint="; a port is in use: give this run other ports with --port-base P (e.g. --port-base $((port_base + 10)))"
    hint="$hint; see $run_dir/learner.log"
  fi
  finish "$learner_rc" "error: the learner failed to start (exit code $learner_rc): see its message above$hint"
fi

start_follower() {
  ((eval)) || return 0
  log_start "$run_dir/logs/evaluator.log"
  "$bin/avdrl-evaluator" run --follow "$control" --run-dir "$run_dir" --episodes "$eval_episodes" \
    --poll-s 2 --timeout-s 2 --out "$run_dir/eval/curve" --quiet >>"$run_dir/logs/evaluator.log" 2>&1 &
  follower=$!
}

if ((answered)); then
  state="training"
  if [ "$envs" = 0 ]; then  # an even share of the run's env copies
    total=$(json_number total_envs <<<"$st")
    envs=$(( ${total:-$actors} / actors ))
    ((envs > 0)) || envs=1
  fi
  for i in $(seq 1 "$actors"); do
    log_start "$run_dir/logs/actor-$i.log"
    "$bin/avdrl-actor" --learner "$control" --envs "$envs" >>"$run_dir/logs/actor-$i.log" 2>&1 &
    actor_pids+=("$!")
  done
  start_follower
  say "learner pid $learner, $actors actor(s) x $envs env copies$( ((eval)) && echo ", an evaluator following the run") on ports $port_base-$((port_base + 2)); Ctrl-C to stop"
  # The learner exits by itself when training is done (or on an error, or when stopped).
  wait "$learner"
  learner_rc=$?
fi
learner=""

# --- After training -------------------------------------------------------------------------------
v=$(final_version)
if ((learner_rc != 0)); then
  state="failed"
  say "error: the learner exited with code $learner_rc (see $run_dir/learner.log); stopping the actors and the evaluator"
  # shellcheck disable=SC2086
  stop_pids 10 $(running $follower "${actor_pids[@]}")
  [ -n "$v" ] && say "the last checkpoint is version $v; to resume: $(resume_command)"
  finish "$learner_rc" "failed"
fi
# Exit code 0: training done, or the learner was stopped from outside (SIGTERM to it alone).
if grep -E '\] (done|stopped) after [0-9]' "$run_dir/learner.log" 2>/dev/null | tail -n 1 | grep -q '\] stopped after'; then
  state="stopped"
  say "the learner was stopped before the end of training (checkpoint version ${v:-none}); stopping the actors and the evaluator"
  # shellcheck disable=SC2086
  stop_pids 10 $(running $follower "${actor_pids[@]}")
  say "to resume: $(resume_command)"
  finish 143 "stopped"
fi
state="done"
steps=$(metrics_last env_steps)
if ((resume)) && [ "$v" = "$resumed_at" ]; then
  say "the run was complete already (checkpoint version $v${steps:+, $steps PPO env steps}): nothing to train; a larger --total-env-steps trains further"
else
  say "training done: checkpoint version ${v:-?}${steps:+, $steps PPO env steps}"
fi
# The actors exit on the learner's "done"; give them 10 s.
wait_exit 10 "${actor_pids[@]}"
# shellcheck disable=SC2086
stop_pids 5 $(running "${actor_pids[@]}")
if ((eval)); then
  [ -n "$follower" ] || start_follower  # the learner ended before it answered: the run was complete
  say "the evaluator finishes the curve (every kept checkpoint up to version ${v:-?}: eval/curve/)..."
  wait "$follower"
  frc=$?
  follower=""
  ((frc == 0)) || say "warning: the evaluator following the run exited with code $frc (see $run_dir/logs/evaluator.log)"
  if [ -n "$v" ]; then
    dest="$run_dir/eval/v$v"
    if [ -f "$dest/summary.json" ]; then
      say "checkpoint version $v was evaluated before: $dest (kept as it is)"
    else
      say "evaluating checkpoint version $v on $eval_episodes fixed-seed episodes into $dest..."
      log_start "$run_dir/logs/final-eval.log"
      mkdir -p "$dest"
      "$bin/avdrl-evaluator" run --checkpoint "$run_dir/checkpoints/$(printf 'ckpt-%010d.pb' "$v")" \
        --episodes "$eval_episodes" --out "$dest" --quiet 2>>"$run_dir/logs/final-eval.log" \
        | tee "$dest/summary.txt" | tee -a "$run_dir/logs/final-eval.log"
      erc=${PIPESTATUS[0]}
      if ((erc != 0)); then
        say "error: the final evaluation failed (exit code $erc); see $run_dir/logs/final-eval.log"
        tail -n 3 "$run_dir/logs/final-eval.log" >&2
        finish "$erc" "failed"
      fi
    fi
  fi
fi
finish 0 "done"
