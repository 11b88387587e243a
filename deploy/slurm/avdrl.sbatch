#!/bin/bash
# One heterogeneous Slurm job: component 0 runs the learner, component 1 runs the actors.
#
#   sbatch deploy/slurm/avdrl.sbatch                  (edit the #SBATCH lines for your cluster first)
#   sbatch deploy/slurm/avdrl.sbatch --set ppo.learning_rate=1e-4 --seed 3
#
# Arguments after the script are avdrl-learner's config overrides: --set FIELD=VALUE (repeatable)
# and --seed N; a requeued job gets them again.
#
# Environment (exported into the job; defaults in brackets):
#   AVDRL_BIN            folder with avdrl-learner / avdrl-actor             [$SLURM_SUBMIT_DIR/build/bin]
#   AVDRL_RUN_DIR        the run dir, on a file system every node sees       [$SLURM_SUBMIT_DIR/runs/slurm-$SLURM_JOB_ID]
#   AVDRL_CONFIG         a RunConfig (.pbtxt); or AVDRL_PRESET (paper | paper_baseline)   [preset paper]
#   AVDRL_TOTAL_ENV_STEPS   override train.total_env_steps                  [the config's]
#   AVDRL_ENVS_PER_ACTOR env copies per actor task (train.num_envs / actor tasks)          [8]
#   AVDRL_PORT_BASE      trajectory port; weights +1, control +2, metrics +3             [5555]
#   AVDRL_KEYS           folder with learner.key, learner.pub, actor.key and allow/ (actor .pub
#                        files), e.g. from deploy/slurm/make_keys.sh; without it the sockets are
#                        plain TCP (--insecure)                                         [none]
#   AVDRL_CHECKPOINT_WAIT_S  how long USR1 waits for the checkpoint before requeueing   [60]
#
# The learner's address is found inside the job: the first node of component 0, as Slurm knows it
# (NodeAddr). Preemption and time limits: Slurm sends USR1 to this script 90 s before the limit
# (--signal=B:USR1@90; "B:" because this shell has to act, and only this shell); the script asks
# the learner for a checkpoint (SIGUSR1), waits until the learner's log shows it written (with its
# version), and requeues the job (--requeue). The rerun finds latest.pb and resumes (--auto-resume); actors are
# stateless and just reconnect. `scontrol requeue` from outside works too: the learner writes a
# final checkpoint on the SIGTERM that precedes it.
#
#SBATCH --job-name=avdrl
#SBATCH --output=avdrl-%j.out
#SBATCH --open-mode=append
#SBATCH --requeue
#SBATCH --signal=B:USR1@90
# -- component 0: the learner (add --gres=gpu:1 --partition=... as your site needs)
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=4
#SBATCH hetjob
# -- component 1: the actors, one task each
#SBATCH --ntasks=2
#SBATCH --cpus-per-task=2
set -uo pipefail

log() { echo "[avdrl.sbatch $(date +%H:%M:%S)] $*"; }
# Trapped first thing: USR1's default action would end this shell.
requeue=0
on_usr1() { requeue=1; }
trap on_usr1 USR1

submit_dir=${SLURM_SUBMIT_DIR:-$PWD}
bin=${AVDRL_BIN:-$submit_dir/build/bin}
run_dir=${AVDRL_RUN_DIR:-$submit_dir/runs/slurm-${SLURM_JOB_ID:-local}}
port=${AVDRL_PORT_BASE:-5555}
envs=${AVDRL_ENVS_PER_ACTOR:-8}
ckpt_wait=${AVDRL_CHECKPOINT_WAIT_S:-60}
keys=${AVDRL_KEYS:-}
restarts=${SLURM_RESTART_COUNT:-0}

for b in avdrl-learner avdrl-actor; do
  [ -x "$bin/$b" ] || { log "error: $bin/$b not found (set AVDRL_BIN)"; exit 1; }
done
mkdir -p "$run_dir"

# The learner's node and the address the other nodes reach it at.
learner_node=$(scontrol show hostnames "${SLURM_JOB_NODELIST_HET_GROUP_0:-${SLURM_JOB_NODELIST:-}}" | head -n 1)
learner_addr=$(scontrol show node "$learner_node" -o 2>/dev/null | grep -o 'NodeAddr=[^ ]*' | cut -d= -f2)
[ -n "$learner_addr" ] || learner_addr=$learner_node
[ -n "$learner_addr" ] || { log "error: cannot tell the learner's node"; exit 1; }
control="tcp://$learner_addr:$((port + 2))"
log "job ${SLURM_JOB_ID:-?} (restart $restarts): learner on $learner_node ($learner_addr), control $control, run dir $run_dir"

source_args=()
if [ -n "${AVDRL_CONFIG:-}" ]; then source_args=(--config "$AVDRL_CONFIG"); else source_args=(--preset "${AVDRL_PRESET:-paper}"); fi
[ -z "${AVDRL_TOTAL_ENV_STEPS:-}" ] || source_args+=(--total-env-steps "$AVDRL_TOTAL_ENV_STEPS")
while (($#)); do
  case "$1" in
    --set|--seed)
      [ $# -ge 2 ] || { log "error: $1 needs a value"; exit 2; }
      source_args+=("$1" "$2"); shift 2 ;;
    *) log "error: unknown argument '$1' (this script takes --set FIELD=VALUE and --seed N)"; exit 2 ;;
  esac
done
learner_security=(--insecure)
actor_security=()
if [ -n "$keys" ]; then
  learner_security=(--curve-secret-key "$keys/learner.key" --curve-allow "$keys/allow")
  actor_security=(--curve-secret-key "$keys/actor.key" --curve-server-key "$keys/learner.pub")
else
  log "warning: AVDRL_KEYS is not set: the learner's sockets are not encrypted (--insecure)"
fi

srun --het-group=0 --ntasks=1 --kill-on-bad-exit=1 \
  "$bin/avdrl-learner" "${source_args[@]}" --run-dir "$run_dir" --auto-resume \
  --trajectory-bind "tcp://0.0.0.0:$port" --weights-bind "tcp://0.0.0.0:$((port + 1))" \
  --control-bind "tcp://0.0.0.0:$((port + 2))" --metrics-bind "0.0.0.0:$((port + 3))" \
  "${learner_security[@]}" &
learner=$!
srun --het-group=1 --kill-on-bad-exit=0 \
  "$bin/avdrl-actor" --learner "$control" --envs "$envs" --threads "${SLURM_CPUS_PER_TASK:-1}" \
  "${actor_security[@]}" &
actors=$!

# The learner acknowledges a USR1 in its log ("checkpoint requested (signal)", then "checkpoint
# .../ckpt-<version>.pb" once written): checkpoints are told apart by version, never by file
# identity (an atomic write's new file often gets the inode the previous one freed).
signal_requests() { grep -c "checkpoint requested (signal)" "$run_dir/learner.log" 2>/dev/null || true; }
# The version of the checkpoint written after the N-th request; nothing while there is none.
signal_checkpoint_version() {
  awk -v n="$1" '/checkpoint requested \(signal\)/ { k++; next }
    k == n && match($0, /checkpoint [^ ]*\/ckpt-[0-9]+\.pb/) {
      v = substr($0, RSTART, RLENGTH); sub(/.*ckpt-/, "", v); sub(/\.pb$/, "", v); print v + 0; exit }' \
    "$run_dir/learner.log" 2>/dev/null
}

# `wait` returns early when USR1 arrives; then checkpoint, requeue and wait for the end.
while kill -0 "$learner" 2>/dev/null; do
  wait "$learner"
  rc=$?
  if ((requeue)); then
    requeue=0
    request=$(($(signal_requests) + 1))
    log "USR1: asking the learner for a checkpoint before the requeue"
    kill -USR1 "$learner" 2>/dev/null  # srun forwards it to the learner task
    version=""
    for ((i = 0; i < ckpt_wait * 10; i++)); do
      version=$(signal_checkpoint_version "$request")
      [ -n "$version" ] && break
      kill -0 "$learner" 2>/dev/null || break
      sleep 0.1
    done
    if [ -n "$version" ]; then
      log "checkpoint written: version $version ($run_dir/checkpoints/latest.pb)"
    else
      log "warning: no checkpoint within ${ckpt_wait} s; requeueing anyway (the SIGTERM writes one)"
    fi
    log "requeueing job $SLURM_JOB_ID"
    scontrol requeue "$SLURM_JOB_ID"
    continue
  fi
  log "learner exited with $rc"
  break
done
wait "$learner" 2>/dev/null
rc=${rc:-$?}
# The learner's "done" broadcast tells the actors to exit; give them a moment, then stop them.
for ((i = 0; i < 100; i++)); do kill -0 "$actors" 2>/dev/null || break; sleep 0.1; done
kill -TERM "$actors" 2>/dev/null
wait "$actors" 2>/dev/null
log "done (learner exit code $rc)"
exit "$rc"
