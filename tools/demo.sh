#!/usr/bin/env bash
# The main job from a fresh Debian 12 machine: install packages, build, run the demo.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install-deps.sh
cmake --preset dev
cmake --build --preset dev --target magcal
./build/dev/tools/magcal --help
