#!/usr/bin/env bash
# The main job from a fresh Debian 12 machine: install packages, build, then run magcald in
# simulation: the RM3100 register-level emulator fed by the simulator (tumbling LEO spacecraft,
# known truth), WMM per sample, online calibration, DDS out. No hardware, RouDi or config needed.
# It ends with a Table 2-style summary against the simulated truth.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install-deps.sh
cmake --preset dev
cmake --build --preset dev --target magcald magcal

state_dir=$(mktemp -d)
trap 'rm -rf "$state_dir"' EXIT
orbits=${MAGCAL_DEMO_ORBITS:-15}
speed=${MAGCAL_DEMO_SPEED:-20000}
echo "== magcald --sim tumbling-leo --speed $speed --orbits $orbits --state-dir $state_dir"
./build/dev/daemon/app/magcald --sim tumbling-leo --speed "$speed" --orbits "$orbits" \
    --state-dir "$state_dir"
echo
echo "== the learned set was persisted in $state_dir:"
ls -l "$state_dir"
echo
echo "More: ./build/dev/tools/magcal --help, and the README's 'Reproduce the paper' section."
