#!/usr/bin/env bash
# The ci scene end to end twice: LIGGGHTS and FreeFEM on the host, and inside the rollsim podman
# image (software.runtime: podman), then a file-by-file comparison of the two results folders.
#   scripts/podman-ci.sh [OUT]        # default OUT=/var/tmp/rollsim-podman-ci
# Environment: CORES (default 1 per run), PARALLEL=1 runs host and podman at the same time,
# SKIP_BUILD=1 skips envs/build-images.sh (otherwise run first; a no-op when the image is current),
# TARGETS (default: the scene's default targets = geometry, materials, DEM, bridge, FEM, ribbon),
# PYTHON (the venv with snakemake; default <repo>/.venv/bin/python).
# Takes about 2 x 4 min on a 2-core VM (DEM ~85 s of it); writes only under OUT.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
OUT="$(realpath -m "${1:-/var/tmp/rollsim-podman-ci}")"
PYTHON="${PYTHON:-$repo/.venv/bin/python}"
CORES="${CORES:-1}"
NICE=(nice -n 19 ionice -c3)
export PYTHONPATH="$repo${PYTHONPATH:+:$PYTHONPATH}"

[[ "${SKIP_BUILD:-0}" == 1 ]] || "$repo/envs/build-images.sh"
mkdir -p "$OUT/host" "$OUT/podman"
printf 'software: {runtime: podman}\n' > "$OUT/podman.yaml"

run() {  # run <mode> [overlay]
  local mode="$1"; shift
  local t0=$(date +%s)
  "${NICE[@]}" "$PYTHON" -m snakemake -s "$repo/Snakefile" --directory "$OUT/$mode" \
    --configfile "$repo/config/scenes/ci.yaml" "$@" --cores "$CORES" --printshellcmds \
    ${TARGETS:-} > "$OUT/$mode.log" 2>&1 || { echo "podman-ci: the $mode run failed, see $OUT/$mode.log" >&2; return 1; }
  echo "podman-ci: $mode run done in $(( $(date +%s) - t0 )) s (log $OUT/$mode.log)"
}

if [[ "${PARALLEL:-0}" == 1 ]]; then
  run host & h=$!
  run podman "$OUT/podman.yaml" & p=$!
  wait $h; wait $p
else
  run host
  run podman "$OUT/podman.yaml"
fi

grep -h "runtime podman\|podman --runtime" "$OUT/podman.log" | head -2 || true
for mode in host podman; do
  for f in "$OUT/$mode"/results/ci/benchmarks/{dem_run,fem_solve}.tsv; do
    [[ -f "$f" ]] && printf '%-7s %-14s %s s\n' "$mode" "$(basename "$f" .tsv)" "$(awk 'NR==2{print $1}' "$f")"
  done
done
"$PYTHON" "$repo/scripts/compare_results.py" "$OUT/host/results/ci" "$OUT/podman/results/ci" \
  --json "$OUT/compare.json"
