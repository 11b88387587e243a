#!/usr/bin/env bash
# Makes the Debian 12 base image the Dockerfiles build on, from Debian's archive alone (no image
# registry needed): debootstrap a minimal bookworm into a temporary folder and import it into
# podman as localhost/avdrl-base:bookworm. Idempotent: an existing image is kept (--force remakes it).
# Needs root, debootstrap and podman (Debian: apt-get install debootstrap podman).
#   deploy/k8s/make_base_image.sh [--name localhost/avdrl-base:bookworm] [--mirror http://deb.debian.org/debian] [--force]
set -euo pipefail
name=localhost/avdrl-base:bookworm
mirror=http://deb.debian.org/debian
force=0
while [ $# -gt 0 ]; do
  case $1 in
    --name) name=$2; shift 2 ;;
    --mirror) mirror=$2; shift 2 ;;
    --force) force=1; shift ;;
    -h|--help) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "make_base_image.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
for tool in debootstrap podman; do
  command -v "$tool" > /dev/null || { echo "make_base_image.sh: $tool is not installed (apt-get install $tool)" >&2; exit 1; }
done
[ "$(id -u)" = 0 ] || { echo "make_base_image.sh: debootstrap needs root" >&2; exit 1; }
if [ "$force" = 0 ] && podman image exists "$name"; then
  echo "make_base_image.sh: $name exists (--force to remake it)"
  exit 0
fi
root=$(mktemp -d /tmp/avdrl-base.XXXXXX)
trap 'rm -rf "$root"' EXIT
start=$(date +%s)
echo "make_base_image.sh: debootstrap bookworm from $mirror (a few minutes)"
debootstrap --variant=minbase bookworm "$root" "$mirror" > "$root.log" 2>&1 \
  || { tail -20 "$root.log" >&2; echo "make_base_image.sh: debootstrap failed (log above)" >&2; exit 1; }
rm -f "$root.log"
# apt inside the image reads the same archive; no recommends, as in scripts/setup.sh.
echo 'APT::Install-Recommends "false";' > "$root/etc/apt/apt.conf.d/90avdrl-no-recommends"
rm -rf "$root"/var/cache/apt/archives/*.deb
tar -C "$root" -c . | podman import --change 'CMD ["/bin/bash"]' - "$name" > /dev/null
echo "make_base_image.sh: $name ($(podman image inspect "$name" --format '{{.Size}}') bytes) in $(( $(date +%s) - start )) s"
