#!/usr/bin/env bash
# Runs every benchmark binary in <build>/bench and prints its tables.
set -euo pipefail
build=${1:-build}
shopt -s nullglob
benches=("$build"/bench/*)
if [[ ${#benches[@]} -eq 0 ]]; then
  echo "no benchmarks were built in $build/bench" >&2
  exit 1
fi
for b in "${benches[@]}"; do
  [[ -x "$b" ]] || continue
  echo "=== $(basename "$b") ==="
  "$b" ${BENCH_ARGS:-}
  echo
done
