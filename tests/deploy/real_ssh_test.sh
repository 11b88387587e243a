#!/usr/bin/env bash
# deploy/hosts/run.sh over real OpenSSH: two sshd daemons started here on 127.0.0.1 (two "hosts",
# hostA and hostB, each its own port, host key and log), a generated user key, and an ssh config
# naming the hosts; the learner goes to hostA and three actors to hostA and hostB with CURVE keys.
# Checks: training reaches its end, every process's log is collected, each sshd accepted the user's
# key for the sessions it served; then a long run stopped with Ctrl-C (SIGINT to run.sh) leaves no
# avdrl process behind and a final checkpoint. Exit 77 (skipped) without sshd.
#   real_ssh_test.sh SOURCE_DIR BIN_DIR
set -uo pipefail
SRC=$1
BIN=$2
SSHD=${SSHD:-/usr/sbin/sshd}
[ -x "$SSHD" ] && command -v ssh > /dev/null && command -v ssh-keygen > /dev/null \
  || { echo "real_ssh_test: no OpenSSH server/client (Debian: apt-get install openssh-server): skipped"; exit 77; }
# sshd run as root wants its privilege-separation folder (Debian's service creates it at boot).
if [ "$(id -u)" = 0 ] && [ ! -d /run/sshd ]; then mkdir -p /run/sshd && chmod 755 /run/sshd; fi
T=$(mktemp -d /tmp/avdrl-ssh.XXXXXX)
chmod 700 "$T"
sshd_pids=()
cleanup() {
  for p in "${sshd_pids[@]}"; do kill "$p" 2>/dev/null; done
  pkill -f -- "$T/keys/" 2>/dev/null
  rm -rf "$T"
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*" >&2
  for f in "$T"/sshd-*.log "$T"/logs*/ssh.log "$T"/logs*/learner.log; do [ -f "$f" ] && { echo "--- $f"; tail -20 "$f"; } >&2; done
  exit 1
}
free_port() { python3 - <<'EOF'
import socket
s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1]); s.close()
EOF
}
# shellcheck source=ports.sh
. "$(dirname "$0")/ports.sh"  # free_port_block N: run.sh's four ports, outside the ephemeral range

ssh-keygen -q -t ed25519 -N '' -f "$T/id" || fail "user key"
cp "$T/id.pub" "$T/authorized_keys"
chmod 600 "$T/authorized_keys"
user=$(id -un)
: > "$T/ssh_config"
for h in hostA hostB; do
  ssh-keygen -q -t ed25519 -N '' -f "$T/hostkey-$h" || fail "host key $h"
  port=$(free_port)
  cat > "$T/sshd-$h.conf" <<EOF
ListenAddress 127.0.0.1
Port $port
HostKey $T/hostkey-$h
PidFile $T/sshd-$h.pid
AuthorizedKeysFile $T/authorized_keys
AuthenticationMethods publickey
PubkeyAuthentication yes
PasswordAuthentication no
KbdInteractiveAuthentication no
UsePAM no
StrictModes no
PermitRootLogin prohibit-password
AllowUsers $user
LogLevel VERBOSE
EOF
  "$SSHD" -D -e -f "$T/sshd-$h.conf" 2> "$T/sshd-$h.log" &
  sshd_pids+=($!)
  cat >> "$T/ssh_config" <<EOF
Host $h
  HostName 127.0.0.1
  Port $port
  User $user
  IdentityFile $T/id
  IdentitiesOnly yes
  UserKnownHostsFile $T/known_hosts
  StrictHostKeyChecking accept-new
  BatchMode yes
  ConnectTimeout 10
EOF
done
ssh_cmd="ssh -F $T/ssh_config"
# Both daemons answer (bounded: 50 tries, 10 s).
for h in hostA hostB; do
  ok=0
  for _ in $(seq 50); do
    if $ssh_cmd "$h" true 2> /dev/null; then ok=1; break; fi
    sleep 0.2
  done
  [ "$ok" = 1 ] || fail "sshd for $h does not accept the key"
done
[ "$($ssh_cmd hostB 'echo $SSH_CONNECTION' | awk '{print $3}')" = 127.0.0.1 ] || fail "not a real ssh session"

"$BIN/avdrl-keygen" --help > /dev/null 2>&1 || fail "no avdrl binaries in $BIN"
"$SRC/deploy/slurm/make_keys.sh" "$T/keys" --bin "$BIN" > /dev/null || fail "make_keys.sh"
cat > "$T/hosts" <<EOF
# two hosts over real ssh
learner hostA 127.0.0.1
actor hostA 2 1
actor hostB 1 1 2
EOF
config() {
  cat > "$T/c.pbtxt" <<EOF
sim { lanes_count: 3 vehicles_count: 15 simulation_frequency_hz: 15 policy_frequency_hz: 5 }
model { architecture: ARCH_MLP }
ppo { num_epochs: 2 }
train { seed: 6 num_envs: 4 steps_per_env: 32 total_env_steps: $1 }
learner { chunk_steps: 16 heartbeat_interval_s: 0.25 heartbeat_liveness: 4 }
EOF
}

# 1. A short run to its end.
config 768
timeout 180 "$SRC/deploy/hosts/run.sh" --hosts "$T/hosts" --config "$T/c.pbtxt" --run-dir "$T/run1" \
  --keys "$T/keys" --bin "$BIN" --port-base "$(free_port_block 4)" --logs "$T/logs1" --ssh "$ssh_cmd" \
  > "$T/run1.out" 2>&1 || fail "run.sh over ssh: $(tail -20 "$T/run1.out")"
grep -q "done after 768 PPO env steps" "$T/logs1/learner.log" || fail "the learner did not finish: $(tail "$T/logs1/learner.log")"
grep -q "CURVE on" "$T/logs1/learner.log" || fail "the learner ran without CURVE"
for a in actor-hostA-1 actor-hostB-1 actor-hostB-2; do
  [ -s "$T/logs1/$a.log" ] || fail "no log $a"
  grep -q "registered with tcp://127.0.0.1:" "$T/logs1/$a.log" || fail "$a did not register: $(tail -5 "$T/logs1/$a.log")"
done
[ -s "$T/logs1/metrics.csv" ] || fail "metrics.csv was not collected"
# Each daemon served sessions with the generated key (learner + actor + cat on hostA; 2 actors on hostB).
for h in hostA hostB; do
  n=$(grep -c "Accepted publickey for $user" "$T/sshd-$h.log")
  [ "$n" -ge 2 ] || fail "sshd $h accepted $n sessions"
done

# 2. Ctrl-C stops everything remote, with a final checkpoint. As a terminal's Ctrl-C does, SIGINT
# goes to run.sh's whole process group (its local ssh clients too); job control gives it its own
# group, and keeps SIGINT from being ignored as it is in a plain background job.
config 100000000
set -m
"$SRC/deploy/hosts/run.sh" --hosts "$T/hosts" --config "$T/c.pbtxt" --run-dir "$T/run2" --keys "$T/keys" \
  --bin "$BIN" --port-base "$(free_port_block 4)" --logs "$T/logs2" --ssh "$ssh_cmd" > "$T/run2.out" 2>&1 &
runner=$!
set +m
ok=0
for _ in $(seq 600); do  # up to 60 s for the three actors to register
  grep -q "actors 3" "$T/logs2/learner.log" 2> /dev/null && { ok=1; break; }
  kill -0 "$runner" 2> /dev/null || break
  sleep 0.1
done
[ "$ok" = 1 ] || fail "the long run did not get its 3 actors: $(tail -20 "$T/run2.out")"
kill -INT -- "-$runner"
rc=0
for _ in $(seq 600); do kill -0 "$runner" 2> /dev/null || break; sleep 0.1; done
kill -0 "$runner" 2> /dev/null && fail "run.sh did not stop within 60 s of Ctrl-C"
wait "$runner"; rc=$?
[ "$rc" = 130 ] || fail "run.sh exited $rc after Ctrl-C, want 130: $(tail -20 "$T/run2.out")"
grep -q "stopped after" "$T/logs2/learner.log" || fail "the learner did not stop cleanly: $(tail -5 "$T/logs2/learner.log")"
[ -s "$T/run2/checkpoints/latest.pb" ] || fail "no final checkpoint"
# Every avdrl process (learner and actors alike name the key folder) is gone.
for _ in $(seq 100); do pgrep -f -- "$T/keys/" > /dev/null || break; sleep 0.1; done
pgrep -af -- "$T/keys/" && fail "processes left behind after Ctrl-C"
echo "real_ssh_test: all checks passed"
