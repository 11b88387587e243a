#!/bin/bash
# Writes the avdrl-curve Secret (CURVE keys of the learner and of the actors) as YAML on stdout:
#   deploy/k8s/make_secret.sh [--bin DIR] [--keys DIR] > secret.yaml && kubectl apply -f secret.yaml
# Keys are made with avdrl-keygen in --keys DIR (default: a temporary folder, removed afterwards;
# pass a folder to keep them, e.g. for `avdrl-learner status` from outside the cluster). The learner
# mounts learner.key and actor.pub, the actors actor.key and learner.pub. Never put keys in images.
set -euo pipefail
bin=$(cd "$(dirname "$0")/../.." && pwd)/build/bin
keys=""
namespace=avdrl
while (($#)); do
  case "$1" in
    --bin) bin=$2; shift 2 ;;
    --keys) keys=$2; shift 2 ;;
    --namespace) namespace=$2; shift 2 ;;
    -h|--help) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "make_secret.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
if [ -z "$keys" ]; then
  keys=$(mktemp -d)
  trap 'rm -rf "$keys"' EXIT
fi
mkdir -p "$keys"
for name in learner actor; do
  [ -f "$keys/$name.key" ] || "$bin/avdrl-keygen" "$keys/$name" >&2
done
cat <<YAML
apiVersion: v1
kind: Secret
metadata:
  name: avdrl-curve
  namespace: $namespace
  labels:
    app.kubernetes.io/part-of: avdrl
type: Opaque
data:
YAML
for f in learner.key learner.pub actor.key actor.pub; do
  echo "  $f: $(base64 -w0 "$keys/$f")"
done
