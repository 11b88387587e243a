#!/bin/bash
# Stands in for ssh in the tests of deploy/hosts/run.sh: drops ssh's options, records the host it
# was asked to reach (in $FAKE_SSH_LOG), and runs the command here with sh, as sshd would there.
while [[ "${1:-}" == -* ]]; do
  case "$1" in
    -o|-p|-i|-l|-F|-J) shift 2 ;;
    *) shift ;;
  esac
done
host=$1
shift
echo "$host $*" >>"${FAKE_SSH_LOG:-/dev/null}"
exec /bin/sh -c "$*"
