#!/usr/bin/env bash
# Builds the Release benchmarks and runs every one of them (or those matching $1) with 5
# repetitions, printing medians. JSON results go to build/bench/results/.
#   tools/bench.sh            # all
#   tools/bench.sh field      # only programs whose name contains "field"
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install-deps.sh >/dev/null
cmake --preset bench >/dev/null
cmake --build --preset bench
mkdir -p build/bench/bench/results
for b in build/bench/bench/*; do
  [ -x "$b" ] && [ -f "$b" ] || continue
  name=$(basename "$b")
  if [ -n "${1:-}" ] && [[ "$name" != *"$1"* ]]; then continue; fi
  echo "=== $name ($(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs))"
  "$b" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true \
       --benchmark_out="build/bench/bench/results/$name.json" --benchmark_out_format=json \
    | grep -E '_median|^-|^Benchmark' || true
done
