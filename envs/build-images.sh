#!/usr/bin/env bash
# Build the rollsim image with podman, from Debian's archive only (no image registry):
#   1. mmdebstrap bookworm -> $CACHE/bookworm-base.tar   (skipped if the tarball exists)
#   2. podman import        -> localhost/rollsim-base:bookworm (skipped if the image exists)
#   3. podman build envs/Containerfile -> localhost/rollsim:bookworm (podman's layer cache makes a
#      rebuild with unchanged inputs a no-op)
# Idempotent: rerun it at will; REBUILD=1 redoes the base tarball and the import.
# Options (environment): IMAGE (default localhost/rollsim:bookworm), CACHE (default
# /var/tmp/rollsim-images), MIRROR (default http://deb.debian.org/debian), TOOLS (apt packages of
# the solver layer, default: all of them), SAVE=1 also writes $CACHE/<name>.tar (podman save, the
# input of `apptainer build`, docs/cluster.md).
# Needs root (or rootless podman with subuids), podman, runc and mmdebstrap:
#   apt-get install podman runc mmdebstrap uidmap
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
SUITE=bookworm
IMAGE="${IMAGE:-localhost/rollsim:$SUITE}"
BASE_IMAGE="localhost/rollsim-base:$SUITE"
CACHE="${CACHE:-/var/tmp/rollsim-images}"
MIRROR="${MIRROR:-http://deb.debian.org/debian}"
SECURITY="${SECURITY:-http://deb.debian.org/debian-security}"
NICE=(nice -n 19 ionice -c3)
# podman on this Debian: crun fails, runc works (see docs/cluster.md)
PODMAN=(podman --runtime runc)

for tool in podman runc mmdebstrap; do
  command -v "$tool" >/dev/null || { echo "build-images: $tool not found (apt-get install podman runc mmdebstrap uidmap)" >&2; exit 1; }
done
mkdir -p "$CACHE"
base_tar="$CACHE/$SUITE-base.tar"
t0=$(date +%s)

if [[ "${REBUILD:-0}" == 1 ]]; then
  rm -f "$base_tar"
  "${PODMAN[@]}" image rm -f "$BASE_IMAGE" >/dev/null 2>&1 || true
fi

if [[ ! -s "$base_tar" ]]; then
  echo "build-images: mmdebstrap $SUITE -> $base_tar"
  "${NICE[@]}" mmdebstrap --variant=minbase --include=ca-certificates --format=tar \
    --aptopt='APT::Install-Recommends "0"' \
    --dpkgopt='path-exclude=/usr/share/doc/*' --dpkgopt='path-exclude=/usr/share/man/*' \
    --dpkgopt='path-exclude=/usr/share/locale/*' --dpkgopt='path-include=/usr/share/doc/*/copyright' \
    "$SUITE" "$base_tar.part" \
    "deb $MIRROR $SUITE main" "deb $MIRROR $SUITE-updates main" "deb $SECURITY $SUITE-security main"
  mv "$base_tar.part" "$base_tar"
else
  echo "build-images: base tarball $base_tar exists"
fi

if ! "${PODMAN[@]}" image exists "$BASE_IMAGE"; then
  echo "build-images: podman import -> $BASE_IMAGE"
  "${NICE[@]}" "${PODMAN[@]}" import --change 'CMD ["/bin/bash"]' "$base_tar" "$BASE_IMAGE" >/dev/null
else
  echo "build-images: $BASE_IMAGE exists"
fi

build_args=(--build-arg "BASE=$BASE_IMAGE")
# The host's CA bundle, mounted read-only for pip only (a TLS-intercepting proxy re-signs PyPI on
# some networks, this one included); HOST_CA= (empty) uses the image's own certificates.
HOST_CA="${HOST_CA-/etc/ssl/certs/ca-certificates.crt}"
if [[ -n "$HOST_CA" && -s "$HOST_CA" ]]; then
  build_args+=(--volume "$HOST_CA:/run/rollsim-host-ca.crt:ro" --build-arg "PIP_CERT=/run/rollsim-host-ca.crt")
fi
[[ -n "${TOOLS:-}" ]] && build_args+=(--build-arg "TOOLS=$TOOLS")
echo "build-images: podman build -> $IMAGE"
# explicit ulimits (as workflow_scripts/common/runtime.py:host_ulimits): podman's defaults are
# refused by runc on container hosts like the reference one ("error setting rlimit type 7" for
# nofile 1048576 > hard limit 20000, "type 6" for nproc above 32768)
lim() { local v cap="${2:-}"; v=$(ulimit "$1")
        if [[ -n "$cap" ]] && { [[ "$v" == unlimited ]] || (( v > cap )); }; then echo "$cap"
        elif [[ "$v" == unlimited ]]; then echo -1; else echo "$v"; fi; }
ULIMITS=(--ulimit "nofile=$(lim -Sn):$(lim -Hn)" --ulimit "nproc=$(lim -Su 32768):$(lim -Hu 32768)")
"${NICE[@]}" "${PODMAN[@]}" build "${ULIMITS[@]}" \
  "${build_args[@]}" -f "$here/Containerfile" -t "$IMAGE" "$here"

"${PODMAN[@]}" run --rm "${ULIMITS[@]}" "$IMAGE" \
  bash -c 'set -e; liggghts -h | grep -m1 "LIGGGHTS (Version" || true; FreeFem++ 2>&1 | grep -m1 -i version || true; python3 --version; snakemake --version'

if [[ "${SAVE:-0}" == 1 ]]; then
  out="$CACHE/$(basename "${IMAGE%%:*}")-${IMAGE##*:}.tar"
  echo "build-images: podman save -> $out"
  "${NICE[@]}" "${PODMAN[@]}" save --format docker-archive -o "$out.part" "$IMAGE" && mv "$out.part" "$out"
fi
size=$("${PODMAN[@]}" image inspect --format '{{.Size}}' "$IMAGE")
echo "build-images: $IMAGE ready, $((size / 1000000)) MB, $(( $(date +%s) - t0 )) s"
