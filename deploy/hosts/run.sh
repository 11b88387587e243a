#!/usr/bin/env bash
# Plain hosts: a learner on one host and actors on others, started over ssh from a hosts file, with
# every process's output collected into a local logs folder.
#
#   deploy/hosts/run.sh --hosts FILE [--config C.pbtxt | --preset NAME] [--total-env-steps N]
#                       [--run-dir DIR] [--keys DIR] [--bin DIR] [--port-base P] [--logs DIR]
#                       [--ssh "ssh -o BatchMode=yes"] [--resume] [--dry-run]
#                       [--set FIELD=VALUE]... [--seed N]    (avdrl-learner's config overrides)
#
# Hosts file, one process group a line ('#' comments):
#   learner HOST [ADDRESS]             ADDRESS: where the actors reach the learner (default HOST)
#   actor   HOST [ENVS [THREADS [N]]]  N actors on HOST with ENVS env copies and THREADS threads each
#                                      (defaults 8, 1, 1)
# Paths (--bin, --config, --run-dir, --keys) must be valid on every host (a shared file system, or
# the same layout everywhere); the run dir lives on the learner's host. --keys DIR holds
# learner.key, learner.pub, actor.key and allow/ (deploy/slurm/make_keys.sh writes them); without it
# the learner listens unencrypted (--insecure). Ctrl-C / SIGTERM stops every remote process by its
# pid (the learner writes its final checkpoint); when training ends by itself, everything exits.
# Logs: DIR/learner.log, DIR/actor-HOST-K.log, DIR/ssh.log, and at the end a copy of the learner's
# learner.log and metrics.csv (DIR/run-learner.log, DIR/metrics.csv). Default DIR: RUN_DIR-logs.
set -uo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)

hosts_file=""
config=""
preset="paper"
total_steps=""
run_dir=""
keys=""
bin="$here/build/bin"
port_base=5555
logs=""
ssh_cmd="ssh -o BatchMode=yes -o ConnectTimeout=10"
resume="--auto-resume"
dry_run=0
overrides=()

usage() {
  cat <<EOF
Usage: $0 --hosts FILE [options]

Starts a learner on one host and actors on others over ssh, from a hosts file, and collects every
process's output into a local logs folder. docs/deployment.md, section 5.

Required:
  --hosts FILE          the hosts file (below)

Config (default: --preset paper):
  --config FILE         a RunConfig in protobuf text format (its path valid on the learner's host)
  --preset NAME         a RunConfig built into avdrl-learner: paper or paper_baseline
  --total-env-steps N   train.total_env_steps: the PPO env steps to train for
  --set FIELD=VALUE     set a RunConfig field, a protobuf field path (repeatable), e.g.
                        --set ppo.learning_rate=1e-4
  --seed N              train.seed (applied after the --set overrides)

Run:
  --run-dir DIR         the run folder, on the learner's host (default: $here/runs/hosts-<time>);
                        a run dir that holds a checkpoint is continued (avdrl-learner --auto-resume)
  --resume              require a checkpoint to continue from (avdrl-learner --resume)
  --keys DIR            CURVE keys: DIR/learner.key, learner.pub, actor.key and allow/
                        (deploy/slurm/make_keys.sh DIR); without it the learner listens
                        unencrypted (--insecure) and a warning is printed
  --port-base P         the learner binds 0.0.0.0 ports P (trajectories), P+1 (weights), P+2
                        (control) and P+3 (Prometheus metrics) (default 5555)
  --bin DIR             the binaries on every host (default: $here/build/bin)

Local side:
  --logs DIR            where the logs go (default: RUN_DIR-logs)
  --ssh "COMMAND"       the ssh command (default: "ssh -o BatchMode=yes -o ConnectTimeout=10")
  --dry-run             print the ssh commands instead of running them

  -h, --help            this text

Hosts file, one process group a line ('#' comments):
  learner HOST [ADDRESS]             ADDRESS: where the actors reach the learner (default HOST)
  actor   HOST [ENVS [THREADS [N]]]  N actors on HOST with ENVS env copies and THREADS threads
                                     each (defaults 8, 1, 1)
Paths (--bin, --config, --run-dir, --keys) must be valid on every host (a shared file system, or
the same layout everywhere). Ctrl-C / SIGTERM stops every remote process by its pid (the learner
writes its final checkpoint); when training ends by itself, everything exits.
Logs: DIR/learner.log, DIR/actor-HOST-K.log, DIR/ssh.log, and at the end copies of the learner's
learner.log and metrics.csv (DIR/run-learner.log, DIR/metrics.csv).
EOF
}
while (($#)); do
  case "$1" in
    --hosts) hosts_file=$2; shift 2 ;;
    --config) config=$2; preset=""; shift 2 ;;
    --preset) preset=$2; config=""; shift 2 ;;
    --total-env-steps) total_steps=$2; shift 2 ;;
    --set) overrides+=(--set "$2"); shift 2 ;;
    --seed) overrides+=(--seed "$2"); shift 2 ;;
    --run-dir) run_dir=$2; shift 2 ;;
    --keys) keys=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --port-base) port_base=$2; shift 2 ;;
    --logs) logs=$2; shift 2 ;;
    --ssh) ssh_cmd=$2; shift 2 ;;
    --resume) resume="--resume"; shift ;;
    --dry-run) dry_run=1; shift ;;
    -h|--help) usage; exit 0 ;;
    *) echo "run.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$hosts_file" ] || { echo "run.sh: --hosts FILE is required (see --help)" >&2; exit 2; }
[ -f "$hosts_file" ] || { echo "run.sh: hosts file '$hosts_file' not found" >&2; exit 2; }
[ -n "$run_dir" ] || run_dir="$here/runs/hosts-$(date +%Y%m%d-%H%M%S)"
[ -n "$logs" ] || logs="$run_dir-logs"
read -r -a ssh_argv <<<"$ssh_cmd"

learner_host=""
learner_addr=""
actor_lines=()
line_no=0
while read -r kind host a b c rest || [ -n "${kind:-}" ]; do
  line_no=$((line_no + 1))
  [ -z "${kind:-}" ] || [ "${kind:0:1}" = "#" ] && continue
  case "$kind" in
    learner)
      [ -z "$learner_host" ] || { echo "run.sh: $hosts_file:$line_no: a second learner line" >&2; exit 2; }
      learner_host=$host
      learner_addr=${a:-$host} ;;
    actor)
      [ -n "${host:-}" ] || { echo "run.sh: $hosts_file:$line_no: actor line without a host" >&2; exit 2; }
      actor_lines+=("$host ${a:-8} ${b:-1} ${c:-1}") ;;
    *) echo "run.sh: $hosts_file:$line_no: unknown kind '$kind' (learner or actor)" >&2; exit 2 ;;
  esac
done <"$hosts_file"
[ -n "$learner_host" ] || { echo "run.sh: $hosts_file has no learner line" >&2; exit 2; }
((${#actor_lines[@]})) || { echo "run.sh: $hosts_file has no actor line" >&2; exit 2; }

control="tcp://$learner_addr:$((port_base + 2))"
learner_args=("$bin/avdrl-learner")
if [ -n "$config" ]; then learner_args+=(--config "$config"); else learner_args+=(--preset "$preset"); fi
[ -z "$total_steps" ] || learner_args+=(--total-env-steps "$total_steps")
learner_args+=("${overrides[@]}")
learner_args+=(--run-dir "$run_dir" "$resume"
  --trajectory-bind "tcp://0.0.0.0:$port_base" --weights-bind "tcp://0.0.0.0:$((port_base + 1))"
  --control-bind "tcp://0.0.0.0:$((port_base + 2))" --metrics-bind "0.0.0.0:$((port_base + 3))")
actor_security=()
if [ -n "$keys" ]; then
  learner_args+=(--curve-secret-key "$keys/learner.key" --curve-allow "$keys/allow")
  actor_security=(--curve-secret-key "$keys/actor.key" --curve-server-key "$keys/learner.pub")
else
  learner_args+=(--insecure)
  echo "run.sh: warning: no --keys: the learner's sockets are not encrypted (--insecure)" >&2
fi

# The remote command: print the pid (for stopping it later), then become the process.
remote() { printf 'echo "avdrl-pid $$"; exec'; printf ' %q' "$@"; }

mkdir -p "$logs"
names=()
hosts=()
pids=()
start() {  # start NAME HOST ARGV...
  local name=$1 host=$2
  shift 2
  local cmd
  cmd=$(remote "$@")
  echo "$(date +%H:%M:%S) $host: $cmd" >>"$logs/ssh.log"
  if ((dry_run)); then
    printf '%s' "${ssh_argv[*]} $host"; printf ' %q' "$cmd"; echo
    return
  fi
  "${ssh_argv[@]}" "$host" "$cmd" >"$logs/$name.log" 2>&1 </dev/null &
  pids+=($!)
  names+=("$name")
  hosts+=("$host")
}

remote_pid() { sed -n 's/^avdrl-pid \([0-9]*\)$/\1/p' "$logs/$1.log" | head -n 1; }

stop_all() {  # SIGTERM every remote process by pid, wait, then SIGKILL what is left
  local sig
  for sig in TERM KILL; do
    local alive=0
    for i in "${!pids[@]}"; do
      kill -0 "${pids[$i]}" 2>/dev/null || continue
      alive=1
      local rp
      rp=$(remote_pid "${names[$i]}")
      [ -n "$rp" ] && "${ssh_argv[@]}" "${hosts[$i]}" "kill -$sig $rp" </dev/null >/dev/null 2>&1
    done
    ((alive)) || return 0
    for _ in $(seq 1 300); do  # up to 30 s for the final checkpoint
      alive=0
      for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
      ((alive)) || return 0
      sleep 0.1
    done
  done
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null; done
}

collect() {
  "${ssh_argv[@]}" "$learner_host" "cat $(printf '%q' "$run_dir/learner.log")" </dev/null >"$logs/run-learner.log" 2>/dev/null
  "${ssh_argv[@]}" "$learner_host" "cat $(printf '%q' "$run_dir/metrics.csv")" </dev/null >"$logs/metrics.csv" 2>/dev/null
}

on_signal() {
  trap - INT TERM
  echo "run.sh: stopping (the learner writes its final checkpoint)..." >&2
  stop_all
  wait 2>/dev/null
  collect
  echo "run.sh: logs in $logs" >&2
  exit 130
}
trap on_signal INT TERM

start learner "$learner_host" "${learner_args[@]}"
for line in "${actor_lines[@]}"; do
  read -r host envs threads count <<<"$line"
  for k in $(seq 1 "$count"); do
    start "actor-$host-$k" "$host" "$bin/avdrl-actor" --learner "$control" --envs "$envs" \
      --threads "$threads" --hostname "$host-$k" "${actor_security[@]}"
  done
done
((dry_run)) && exit 0
echo "run.sh: learner on $learner_host ($control), ${#actor_lines[@]} actor line(s); logs in $logs" >&2

# The learner ends the run (done, or an error); the actors follow its "done" broadcast.
wait "${pids[0]}"
rc=$?
for _ in $(seq 1 150); do
  alive=0
  for p in "${pids[@]:1}"; do kill -0 "$p" 2>/dev/null && alive=1; done
  ((alive)) || break
  sleep 0.1
done
stop_all
wait 2>/dev/null
collect
echo "run.sh: learner exited with $rc; logs in $logs" >&2
exit "$rc"
