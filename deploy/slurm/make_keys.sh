#!/bin/bash
# Writes the CURVE keys a secure avdrl job needs into DIR (default ./avdrl-keys):
#   learner.key  learner.pub  actor.key  actor.pub  allow/actor.pub
# Then: AVDRL_KEYS=DIR sbatch deploy/slurm/avdrl.sbatch. Keep DIR readable by you only.
#   deploy/slurm/make_keys.sh [DIR] [--bin BINDIR]
set -euo pipefail
dir=avdrl-keys
bin=$(cd "$(dirname "$0")/../.." && pwd)/build/bin
while (($#)); do
  case "$1" in
    --bin) bin=$2; shift 2 ;;
    -h|--help) sed -n '2,6p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) dir=$1; shift ;;
  esac
done
mkdir -p "$dir/allow"
chmod 700 "$dir"
"$bin/avdrl-keygen" "$dir/learner"
"$bin/avdrl-keygen" "$dir/actor"
cp "$dir/actor.pub" "$dir/allow/actor.pub"
echo "make_keys.sh: keys in $dir (allow-list: $dir/allow)"
