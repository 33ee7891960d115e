#!/usr/bin/env bash
# consumer_test.sh BUILD_DIR PROJECT_DIR: the CMake package and magcal.pc as a ground simulator
# uses them. Installs magcal's components dev and data from BUILD_DIR into a fresh prefix (outside
# the build tree, so the installed libraries must not fall back to the source tree's data), then
# builds and runs the consumer program twice: with find_package(magcal CONFIG) and with
# pkg-config. Each run evaluates WMM2025 at a NOAA test point (project/main.cpp).
set -euo pipefail
build=$1
project=$2
work=$(mktemp -d /tmp/magcal-consumer.XXXXXX)
trap 'rm -rf "$work"' EXIT
prefix=$work/prefix

for component in dev data; do
  cmake --install "$build" --prefix "$prefix" --component "$component" >/dev/null
done
echo "installed into $prefix:"
(cd "$prefix" && find . -name '*.a' -o -name 'magcalConfig.cmake' -o -name magcal.pc \
   -o -name 'wmm2025.wmm' | sort)
test -f "$prefix/include/magcal/field/reference_field.hpp"
test ! -e "$prefix/bin" || { echo "component dev installed programs"; exit 1; }
data=$prefix/share/magcal/wmm

echo "== find_package(magcal CONFIG)"
cmake -S "$project" -B "$work/cmake-build" -G Ninja -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_BUILD_TYPE=Release | grep -E 'consumer:|Error' || true
cmake --build "$work/cmake-build"
MAGCAL_MODEL_PATH=$data "$work/cmake-build/consumer" "$data"

echo "== pkg-config magcal"
libdir=$(dirname "$(find "$prefix" -name magcal.pc)")
flags=$(PKG_CONFIG_PATH=$libdir pkg-config --cflags --libs magcal)
echo "pkg-config --cflags --libs magcal: $flags"
# shellcheck disable=SC2086
c++ -O1 -o "$work/consumer-pc" "$project/main.cpp" $flags
MAGCAL_MODEL_PATH=$data "$work/consumer-pc" "$data"

echo "== without MAGCAL_MODEL_PATH the installed tree's data is not found by chance"
if out=$(env -u MAGCAL_MODEL_PATH "$work/cmake-build/consumer" "$data" 2>&1); then
  echo "consumer found $data without MAGCAL_MODEL_PATH: $out"; exit 1
fi
echo "expected failure: $out"
