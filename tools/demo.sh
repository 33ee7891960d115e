#!/usr/bin/env bash
# The main job from a fresh Debian 12 machine: install packages, build, run the demo.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install-deps.sh
cmake --preset dev
cmake --build --preset dev --target magcal

# The demo at this stage: `magcal field`, the reference field the calibrator compares against.
M=./build/dev/tools/magcal
say() { printf '\n== %s\n$ %s\n' "$1" "${*:2}"; }

say "One point, WGS84 geodetic (lat_deg,lon_deg,alt_m): 45 N, 100 W, 400 km, readable" \
    magcal field --time 2026-12-14T00:00:00Z --frame geodetic --pos 45,-100,400000
"$M" field --time 2026-12-14T00:00:00Z --frame geodetic --pos 45,-100,400000

say "A spacecraft position in GCRS (J2000/ECI, metres) at the same instant, as JSON" \
    magcal field --time 2026-12-14T00:00:00Z --frame gcrs --pos 4500000,-3800000,3700000 --json
"$M" field --time 2026-12-14T00:00:00Z --frame gcrs --pos 4500000,-3800000,3700000 --json

say "The model follows the date: 2018 telemetry uses WMM2015v2, 2026 uses WMM2025" \
    magcal field --time 2018-06-01T00:00:00Z --frame geodetic --pos 80,0,0 --json
"$M" field --time 2018-06-01T00:00:00Z --frame geodetic --pos 80,0,0 --json | grep -E '"(model|F_nT)"'

say "A telemetry stream: CSV in (design.md format), reference-field columns appended" \
    magcal field --csv -
printf '%s\n' "time_utc,eci_x_m,eci_y_m,eci_z_m" \
    "2026-12-14T00:00:00Z,6778137,0,0" \
    "2026-12-14T00:05:00Z,6283000,0,2541000" \
    "2026-12-14T00:10:00Z,4867000,0,4717000" |
    "$M" field --csv - | cut -d, -f1,5,13,17

say "Bad input is refused with a message that names the value (exit status 1)" \
    magcal field --time 2026-12-14T00:00:00Z --frame geodetic --pos 45,-100,900000
status=0
"$M" field --time 2026-12-14T00:00:00Z --frame geodetic --pos 45,-100,900000 2>&1 || status=$?
echo "(exit status $status)"

say "Installing a model from NOAA's coefficient file: byte-identical to the shipped one" \
    magcal field import-cof data/wmm/WMM2025.COF --out "\$TMP"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$M" field import-cof data/wmm/WMM2025.COF --out "$tmp"
cmp "$tmp/wmm2025.wmm.cof" data/wmm/wmm2025.wmm.cof && echo "identical to data/wmm/wmm2025.wmm.cof"

printf '\nMore: %s field --help\n' "$M"
