#!/usr/bin/env bash
# Builds the libFuzzer harnesses of tests/fuzz (clang, ASan + UBSan, build/fuzz) and runs them.
#
#   tools/fuzz.sh [NAME|all] [SECONDS]   fuzz NAME (default: all, one after another) for SECONDS
#                                        each (default 60), niced; new findings are written to
#                                        build/fuzz/findings/NAME/ (crash-*, timeout-*, oom-*)
#   tools/fuzz.sh --list                 the harness names
#   tools/fuzz.sh --build                build only
#
# Each run starts from the seed corpus tests/fuzz/corpus/NAME plus its regression inputs
# tests/fuzz/regressions/NAME, and keeps what it learns in build/fuzz/corpus/NAME (so a second
# run continues). Uses the dictionary tests/fuzz/dict/NAME.dict. Limits per input: 10 s, 2 GB
# RSS, inputs up to 64 KiB (larger seeds are still read). The last line per harness is
# libFuzzer's summary (executions, rate, peak RSS); the exit status is non-zero if any harness
# found a crash, leak, timeout or out-of-memory. A finding becomes a regression input: copy the
# file into tests/fuzz/regressions/NAME/ (the suite replays it; fix the bug first).
#
# Environment: FUZZ_JOBS (parallel builds, default 2), FUZZ_FLAGS (extra libFuzzer flags),
# FUZZ_NO_BUILD=1 (run what is built, e.g. while another build runs in build/fuzz),
# TMPDIR (the harnesses' scratch files; default /dev/shm when writable),
# CC/CXX (default clang-14/clang++-14). Needs clang-14 and libclang-rt-14-dev (the libFuzzer
# runtime; Debian also ships it as libfuzzer-14-dev).
set -euo pipefail
cd "$(dirname "$0")/.."

HARNESSES=(telemetry_csv iso8601 daemon_config coefficient_import wmm_reader param_set_file
  state_store estimator_blob policy_command)

if [ "${1:-}" = "--list" ]; then
  printf '%s\n' "${HARNESSES[@]}"
  exit 0
fi
build_only=0
if [ "${1:-}" = "--build" ]; then
  build_only=1
  shift
fi
name=${1:-all}
seconds=${2:-60}
if [ "$name" = "all" ]; then
  selected=("${HARNESSES[@]}")
else
  found=0
  for h in "${HARNESSES[@]}"; do
    [ "$h" = "$name" ] && found=1
  done
  if [ $found -eq 0 ]; then
    echo "fuzz.sh: unknown harness '$name' (tools/fuzz.sh --list)" >&2
    exit 2
  fi
  selected=("$name")
fi
case "$seconds" in
  '' | *[!0-9]*)
    echo "fuzz.sh: SECONDS must be a whole number, got '$seconds'" >&2
    exit 2
    ;;
esac

export CC=${CC:-clang-14} CXX=${CXX:-clang++-14}
for tool in "$CC" "$CXX"; do
  if ! command -v "$tool" >/dev/null; then
    echo "fuzz.sh: $tool not found (Debian: apt-get install clang-14 libclang-rt-14-dev)" >&2
    exit 1
  fi
done
if command -v ccache >/dev/null; then
  export CMAKE_C_COMPILER_LAUNCHER=ccache CMAKE_CXX_COMPILER_LAUNCHER=ccache
  # The coverage ignore list changes the objects but not the command line: hash its contents.
  export CCACHE_EXTRAFILES=$PWD/tests/fuzz/coverage_ignorelist.txt
fi
if [ "${FUZZ_NO_BUILD:-0}" != "1" ]; then
  cmake --preset fuzz >/dev/null
  targets=()
  for h in "${selected[@]}"; do
    targets+=("fuzz_$h")
  done
  nice cmake --build --preset fuzz -j "${FUZZ_JOBS:-2}" --target "${targets[@]}"
fi
[ $build_only -eq 1 ] && exit 0

bin=build/fuzz/fuzz
status=0
# The file-based harnesses (wmm_reader, coefficient_import) write each input to a scratch
# directory under TMPDIR; on tmpfs that costs a third of what it costs on a disk.
if [ -z "${TMPDIR:-}" ] && [ -d /dev/shm ] && [ -w /dev/shm ]; then
  export TMPDIR=/dev/shm
fi
for h in "${selected[@]}"; do
  work=build/fuzz/corpus/$h
  findings=build/fuzz/findings/$h
  mkdir -p "$work" "$findings"
  seeds=(tests/fuzz/corpus/"$h")
  [ -d tests/fuzz/regressions/"$h" ] && seeds+=(tests/fuzz/regressions/"$h")
  echo "fuzz.sh: $h for ${seconds} s (corpus $work, findings $findings)"
  # -fork=0: one process; -print_final_stats: executions and rate for the README.
  # shellcheck disable=SC2086
  if ! ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0 \
    UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    nice -n 10 "$bin/fuzz_$h" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -max_len=65536 -dict=tests/fuzz/dict/"$h".dict -artifact_prefix="$findings/" \
    -print_final_stats=1 ${FUZZ_FLAGS:-} "$work" "${seeds[@]}" >"$findings/../$h.log" 2>&1; then
    status=1
    echo "fuzz.sh: $h FOUND SOMETHING: see $findings/ and build/fuzz/findings/$h.log" >&2
  fi
  grep -E '^(stat::number_of_executed_units|stat::average_exec_per_sec|stat::peak_rss_mb)' \
    "build/fuzz/findings/$h.log" | tr '\n' ' ' | sed "s/^/fuzz.sh: $h: /"
  echo
done
exit $status
