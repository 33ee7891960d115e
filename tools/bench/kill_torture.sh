#!/bin/sh
# kill -9 torture of magcald at bench scale: the suite's daemon_magcald_faults_test with
# KILLS kills (default 1000) instead of 200. Prints the test's figure line (kills, acked
# activations, in-flight kills, corrupt loads, reused versions, seed, wall time).
#
# Usage: tools/bench/kill_torture.sh [KILLS] [SEED]
#   BUILD_DIR (default build/dev) is where the test was built (cmake --build --preset dev
#   --target daemon_magcald_faults_test).
set -eu
here=$(cd "$(dirname "$0")/../.." && pwd)
build=${BUILD_DIR:-$here/build/dev}
kills=${1:-1000}
seed=${2:-}
exe=$(find "$build/tests/integration/daemon" -maxdepth 2 -name daemon_magcald_faults_test -type f \
      -perm -u+x 2>/dev/null | head -n 1)
if [ -z "$exe" ]; then
    echo "kill_torture: daemon_magcald_faults_test not built under $build" \
         "(cmake --build --preset dev --target daemon_magcald_faults_test)" >&2
    exit 2
fi
echo "kill_torture: $kills kills, $(nproc) cores, $(date -u +%Y-%m-%dT%H:%M:%SZ)," \
     "commit $(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo unknown)"
MAGCAL_KILL_ITERATIONS=$kills MAGCAL_KILL_SEED=$seed "$exe" --gtest_filter='MagcaldKill.*' --gtest_brief=1
