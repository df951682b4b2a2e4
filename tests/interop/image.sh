#!/usr/bin/env bash
# The Containerfile, built and one shard run in it (deploy/README.md): podman
# from Debian's packages, the base made from Debian's packages by
# debootstrap (no image registry is reachable here), the image built with
# chroot isolation, then one shard of the example study run in the image
# and compared with the same shard run by the host's binary.
#
# podman run needs crun to set the container's rlimits, which this machine
# kind's sandbox refuses ("setrlimit RLIMIT_NOFILE: Operation not
# permitted"); where it does, the shard runs in the image's own root
# filesystem under chroot as the image's user instead (its binary, its
# glibc, its files), and the script says which. Fails if podman or the
# base cannot be had.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
cargo build --release --quiet
if ! command -v podman >/dev/null || ! command -v debootstrap >/dev/null; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends podman debootstrap >/dev/null
fi
work=$(mktemp -d)
container=
trap '[ -z "$container" ] || podman rm -f "$container" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
base=localhost/debian:bookworm-minbase
if ! podman image exists "$base"; then
  rootfs=${NEEDLE_TWIN_ROOTFS:-$work/rootfs}
  [ -x "$rootfs/bin/sh" ] || debootstrap --variant=minbase bookworm "$rootfs" http://deb.debian.org/debian > "$work/debootstrap.log" \
    || { tail -20 "$work/debootstrap.log"; echo "error: debootstrap could not make the base"; exit 1; }
  tar -C "$rootfs" -c . | podman import - "$base" > /dev/null
fi
podman build --quiet --isolation chroot --build-arg BASE="$base" -t needle-twin:ci -f Containerfile . > /dev/null
echo "built needle-twin:ci from $base"

# One shard of the example study, in the image and on the host.
shard=1/3
mkdir -p "$work/host" "$work/image"
target/release/needle-twin sweep assets/study.toml --shard "$shard" --out "$work/host" > /dev/null
if podman run --rm --cgroups=disabled -v "$work/image:/results" needle-twin:ci \
     sweep /study/assets/study.toml --shard "$shard" --out /results > "$work/run.log" 2>&1; then
  echo "ran the shard with podman run"
else
  grep -qE "setrlimit|cgroup" "$work/run.log" || { cat "$work/run.log"; echo "error: podman run failed"; exit 1; }
  # A container's own writable root filesystem, mounted, not started.
  container=$(podman create needle-twin:ci)
  m=$(podman mount "$container")
  chroot --userspec=10001:10001 "$m" /usr/local/bin/needle-twin sweep /study/assets/study.toml \
    --shard "$shard" --out /results > /dev/null
  cp "$m"/results/* "$work/image/"
  echo "podman run cannot set rlimits here (the sandbox refuses crun's setrlimit): ran the shard in the image's root filesystem under chroot, as its user 10001"
fi
# The same tables, byte for byte, whichever binary ran them.
for t in targets points; do
  name=study.shard-1-of-3.$t.parquet
  cmp "$work/host/$name" "$work/image/$name" \
    || { echo "error: the image's $name differs from the host's"; exit 1; }
done
echo "image passed: shard $shard in the image equals the host's, byte for byte"
