#!/usr/bin/env bash
# The container image for real, with podman: the base image from Debian's archive
# (deploy/k8s/make_base_image.sh, cached as localhost/avdrl-base:bookworm), the runtime image around
# this build's binaries (deploy/k8s/Dockerfile.prebuilt), `avdrl-learner --help` inside it, and a
# short training run in containers: a learner and two actors, CURVE keys mounted read-only, host
# networking on 127.0.0.1 only; the test waits for the learner's /readyz, sees both actors register
# over CURVE and training reach its end, then removes everything it made. Exit 77 (skipped), naming
# the reason, without root, podman, runc or debootstrap.
#   container_test.sh SOURCE_DIR BIN_DIR
set -uo pipefail
SRC=$1
BIN=$2
skip() { echo "container_test: $*: skipped"; exit 77; }
[ "$(id -u)" = 0 ] || skip "needs root (debootstrap, podman)"
for t in podman runc debootstrap catatonit curl; do command -v "$t" > /dev/null || skip "no $t (apt-get install podman runc debootstrap catatonit curl)"; done
# This workplace's VMs refuse crun's default rlimits and its cgroup handling (docs/deployment.md 4):
# runc with the host's limits works.
export CONTAINERS_CONF="$SRC/deploy/k8s/containers.conf"
P=(podman --runtime runc)
RUN=("${P[@]}" run --ulimit host --network host)
T=$(mktemp -d /tmp/avdrl-container.XXXXXX)
tag=localhost/avdrl:test-$$
names=()
cleanup() {
  for n in "${names[@]}"; do "${P[@]}" rm -f "$n" > /dev/null 2>&1; done
  "${P[@]}" rmi -f "$tag" > /dev/null 2>&1
  rm -rf "$T"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; for n in "${names[@]}"; do echo "--- $n" >&2; "${P[@]}" logs "$n" 2>&1 | tail -15 >&2; done; exit 1; }
# shellcheck source=ports.sh
. "$(dirname "$0")/ports.sh"  # free_port_block N: host ports outside the ephemeral range

start=$(date +%s)
"$SRC/deploy/k8s/make_base_image.sh" || fail "make_base_image.sh"
mkdir -p "$T/ctx" && cp -r "$BIN" "$T/ctx/bin"
"${P[@]}" build --network host -q -f "$SRC/deploy/k8s/Dockerfile.prebuilt" -t "$tag" "$T/ctx" > "$T/build.log" 2>&1 \
  || { tail -30 "$T/build.log" >&2; fail "podman build"; }
echo "container_test: image built ($(( $(date +%s) - start )) s since the start)"
"${RUN[@]}" --rm "$tag" avdrl-learner --help > "$T/help.txt" 2>&1 || fail "avdrl-learner --help in the image: $(cat "$T/help.txt")"
grep -q -- "--run-dir" "$T/help.txt" || fail "avdrl-learner --help: $(head "$T/help.txt")"
"${RUN[@]}" --rm "$tag" avdrl-evaluator --help > /dev/null 2>&1 || fail "avdrl-evaluator does not start in the image"
[ "$("${RUN[@]}" --rm "$tag" id -u)" = 10001 ] || fail "the image does not run as uid 10001"

# Keys and a run dir the image's user (10001) may read and write.
"$SRC/deploy/slurm/make_keys.sh" "$T/keys" --bin "$BIN" > /dev/null || fail "make_keys.sh"
mkdir -p "$T/run"
steps=1536
cat > "$T/c.pbtxt" <<EOF
sim { lanes_count: 3 vehicles_count: 15 simulation_frequency_hz: 15 policy_frequency_hz: 5 }
model { architecture: ARCH_MLP }
ppo { num_epochs: 2 }
train { seed: 6 num_envs: 4 steps_per_env: 32 total_env_steps: $steps }
learner { chunk_steps: 16 heartbeat_interval_s: 0.25 heartbeat_liveness: 8 }
EOF
chown -R 10001:10001 "$T/keys" "$T/run"
chmod 644 "$T/c.pbtxt"
b=$(free_port_block 4) || fail "no free ports"; p1=$b; p2=$((b + 1)); p3=$((b + 2)); pm=$((b + 3))
names+=(avdrl-test-learner-$$)
"${RUN[@]}" -d --name "avdrl-test-learner-$$" -v "$T/run:/var/lib/avdrl/run" -v "$T/keys:/etc/avdrl/keys:ro" \
  -v "$T/c.pbtxt:/etc/avdrl/run.pbtxt:ro" "$tag" \
  avdrl-learner --config /etc/avdrl/run.pbtxt --run-dir /var/lib/avdrl/run --auto-resume \
  --trajectory-bind "tcp://127.0.0.1:$p1" --weights-bind "tcp://127.0.0.1:$p2" --control-bind "tcp://127.0.0.1:$p3" \
  --metrics-bind "127.0.0.1:$pm" --curve-secret-key /etc/avdrl/keys/learner.key --curve-allow /etc/avdrl/keys/allow \
  > /dev/null || fail "the learner container does not start"
ready=0
for _ in $(seq 300); do  # /readyz within 30 s
  curl -fsS "http://127.0.0.1:$pm/readyz" > /dev/null 2>&1 && { ready=1; break; }
  sleep 0.1
done
[ "$ready" = 1 ] || fail "the learner's /readyz did not answer"
for k in 1 2; do
  names+=(avdrl-test-actor$k-$$)
  "${RUN[@]}" -d --name "avdrl-test-actor$k-$$" -v "$T/keys:/etc/avdrl/keys:ro" "$tag" \
    avdrl-actor --learner "tcp://127.0.0.1:$p3" --envs 2 --threads 1 --hostname "container-$k" \
    --curve-secret-key /etc/avdrl/keys/actor.key --curve-server-key /etc/avdrl/keys/learner.pub > /dev/null \
    || fail "actor container $k does not start"
done
rc=$(timeout 180 "${P[@]}" wait "avdrl-test-learner-$$") || fail "the learner did not finish within 180 s"
[ "$rc" = 0 ] || fail "the learner exited $rc"
logs=$("${P[@]}" logs "avdrl-test-learner-$$" 2>&1)
# (Logs go into variables first: with pipefail, `grep -q` closing a pipe early would fail it.)
grep -q "CURVE on" <<< "$logs" || fail "the learner ran without CURVE"
grep -q "done after $steps PPO env steps" <<< "$logs" || fail "training did not reach $steps steps"
for k in 1 2; do
  alog=$("${P[@]}" logs "avdrl-test-actor$k-$$" 2>&1)
  grep -q "registered with tcp://127.0.0.1:$p3" <<< "$alog" || fail "actor $k did not register"
done
[ -s "$T/run/checkpoints/latest.pb" ] || fail "no checkpoint in the mounted run dir"
echo "container_test: containers trained with CURVE ($(( $(date +%s) - start )) s since the start)"

# --- The Kubernetes manifests under `podman kube play` ---------------------------------------------
# deploy/k8s rendered by kubectl kustomize, then tests/deploy/kube_play_overlay.py turns it into what
# podman 4.3 plays on one machine (a StatefulSet becomes a Deployment with a PersistentVolumeClaim,
# Secrets become host folders, host networking on 127.0.0.1; the script's docstring lists it all).
if ! command -v kubectl > /dev/null; then
  echo "container_test: no kubectl (for kubectl kustomize): the kube play part is skipped"
  echo "container_test: all checks passed in $(( $(date +%s) - start )) s (image and containers only)"
  exit 0
fi
K="$T/kube"
mkdir -p "$K/keys/learner" "$K/keys/allow" "$K/keys/actor"
cp "$T/keys/learner.key" "$K/keys/learner/"
cp "$T/keys/allow/"* "$K/keys/allow/"
cp "$T/keys/actor.key" "$T/keys/learner.pub" "$K/keys/actor/"
# As Kubernetes mounts a Secret with fsGroup 10001 and defaultMode 0440: root's files, the group may read.
chown -R 0:10001 "$K/keys"
chmod 0750 "$K"/keys/*
chmod 0440 "$K"/keys/*/*
b=$(free_port_block 5) || fail "no free ports"; q1=$b; q2=$((b + 1)); q3=$((b + 2)); qm=$((b + 3)); ql=$((b + 4))
printf '%s\n' \
  'sim { lanes_count: 3 vehicles_count: 15 simulation_frequency_hz: 15 policy_frequency_hz: 5 }' \
  'model { architecture: ARCH_MLP }' 'ppo { num_epochs: 2 }' \
  'train { seed: 7 num_envs: 4 steps_per_env: 32 total_env_steps: 100000000 }' \
  "learner { chunk_steps: 16 heartbeat_interval_s: 0.5 heartbeat_liveness: 10 control_local_bind: \"tcp://127.0.0.1:$ql\" }" \
  > "$K/run.pbtxt"
kubectl kustomize "$SRC/deploy/k8s" > "$K/rendered.yaml" 2> "$K/kustomize.log" || fail "kubectl kustomize: $(cat "$K/kustomize.log")"
/usr/bin/python3 "$SRC/tests/deploy/kube_play_overlay.py" "$K/rendered.yaml" "$K/play.yaml" --image "$tag" \
  --keys "$K/keys" --config "$K/run.pbtxt" --ports "$q1,$q2,$q3,$qm,$ql" --actors 2 || fail "kube_play_overlay.py"
kube_down() {  # also what an interrupted earlier run left
  "${P[@]}" kube down "$K/play.yaml" > /dev/null 2>&1
  local pods; pods=$("${P[@]}" pod ps --format '{{.Name}}' | grep -- '^avdrl-.*-test-pod-' || true)
  for p in $pods; do "${P[@]}" pod rm -f "$p" > /dev/null 2>&1; done
  "${P[@]}" volume rm -f avdrl-learner-run-test avdrl-config-test > /dev/null 2>&1
}
cleanup_kube() { kube_down; cleanup; }
trap cleanup_kube EXIT
kube_down
"${P[@]}" kube play "$K/play.yaml" > "$K/play.log" 2>&1 || fail "podman kube play: $(tail -20 "$K/play.log")"
container() {  # the container whose name matches $1
  local all; all=$("${P[@]}" ps -a --format '{{.Names}}'); grep -- "$1" <<< "$all" | head -1
}
learner=$(container 'avdrl-learner-test-pod-0-learner')
[ -n "$learner" ] || fail "kube play started no learner container: $("${P[@]}" ps -a --format '{{.Names}} {{.Status}}')"
names+=("$learner")
metric() { curl -fsS "http://127.0.0.1:$qm/metrics" 2> /dev/null | awk -v m="$1" '$1 == m { print $2 }'; }
wait_for() {  # wait_for SECONDS COMMAND...: poll every 0.2 s
  local n=$(( $1 * 5 )); shift
  for _ in $(seq "$n"); do "$@" && return 0; sleep 0.2; done
  return 1
}
ready() { curl -fsS "http://127.0.0.1:$qm/readyz" > /dev/null 2>&1; }
wait_for 60 ready || fail "the learner pod's /readyz did not answer"
two_actors() { [ "$(metric avdrl_learner_actors_alive)" = 2 ]; }
wait_for 90 two_actors || fail "the actors Deployment (2 replicas) did not register: actors_alive=$(metric avdrl_learner_actors_alive)"
version() { local v; v=$(metric avdrl_learner_policy_version); echo "${v%.*}"; }
v0=$(version)
progressed() { [ "$(version)" -ge $(( v0 + 3 )) ]; }
wait_for 90 progressed || fail "training did not progress from version $v0"
[ -n "$(container 'avdrl-learner-test-pod-0-evaluator')" ] || fail "no evaluator sidecar"
echo "container_test: kube play: learner ready, 2 actors, training at version $(version)"

# An actor that dies (its process killed, as a crash or the OOM killer would) is replaced
# (restartPolicy Always), and training goes on with two actors. (`podman kill` would count as
# stopped by the user, which no restart policy undoes.)
actor=$(container 'avdrl-actor-test-pod-0-actor')
[ -n "$actor" ] || fail "no actor container"
restarts0=$("${P[@]}" inspect --format '{{.RestartCount}}' "$actor")
init=$("${P[@]}" inspect --format '{{.State.Pid}}' "$actor")  # tini, the image's entrypoint
victim=$(pgrep -P "$init" | head -1)
[ -n "$victim" ] || fail "no avdrl-actor process under the container's tini ($init)"
kill -KILL "$victim" || fail "kill $victim"
restarted() {
  [ "$("${P[@]}" inspect --format '{{.RestartCount}}' "$actor" 2> /dev/null)" -gt "$restarts0" ] &&
    [ "$("${P[@]}" inspect --format '{{.State.Running}}' "$actor" 2> /dev/null)" = true ]
}
wait_for 60 restarted || fail "the killed actor was not replaced"
wait_for 90 two_actors || fail "the replaced actor did not rejoin: actors_alive=$(metric avdrl_learner_actors_alive)"
echo "container_test: kube play: a killed actor was replaced and rejoined"

# The learner pod restarted resumes from its volume.
vbefore=$(version)
pods=$("${P[@]}" pod ps --format '{{.Name}}')
pod=$(grep -- 'avdrl-learner-test-pod-0' <<< "$pods" | head -1)
"${P[@]}" pod restart "$pod" > /dev/null || fail "podman pod restart $pod"
resumed() { local l; l=$("${P[@]}" logs "$learner" 2>&1); grep -q "resumed .* at policy version" <<< "$l"; }
wait_for 60 resumed || fail "the restarted learner did not resume from its volume: $("${P[@]}" logs --tail 20 "$learner" 2>&1)"
wait_for 60 ready || fail "the restarted learner pod's /readyz did not answer"
vafter=$(version)
[ "$vafter" -ge $(( vbefore - 3 )) ] || fail "the learner resumed at version $vafter, it was at $vbefore"
joined() { local l; l=$("${P[@]}" logs "$learner" 2>&1); grep -E "joined|left|dead|timed out" <<< "$l" | tail -8; }
wait_for 90 two_actors || fail "the actors did not rejoin the restarted learner: actors_alive=$(metric avdrl_learner_actors_alive); $(joined)"
echo "container_test: kube play: the learner pod restarted and resumed at version $vafter (was $vbefore)"
kube_down
left=$("${P[@]}" ps -a --format '{{.Names}}')
if grep -q -- 'avdrl-learner-test-pod\|avdrl-actor-test-pod' <<< "$left"; then
  fail "kube down left containers"
fi
echo "container_test: all checks passed in $(( $(date +%s) - start )) s"
