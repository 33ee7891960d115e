#!/usr/bin/env bash
# The whole test suite from a fresh Debian 12 machine: install packages, configure, build, test.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install-deps.sh
cmake --preset dev
cmake --build --preset dev
ctest --preset dev "$@"
