#!/usr/bin/env bash
# The whole test suite from a fresh Debian 12 machine: install packages, configure, build, test
# (preset dev), the sanitizer stages (presets asan-ubsan and tsan, on the subsets below), then
# the deployment test.
#
#   tools/test.sh [CTEST_ARGS...]   arguments go to the dev suite's ctest only
#
# Environment: MAGCAL_SANITIZERS=0 skips the sanitizer stages (it says so; default 1: they run);
# MAGCAL_STAGES (default "dev asan-ubsan tsan deploy") picks stages, e.g. MAGCAL_STAGES=tsan to
# re-run that one alone; MAGCAL_JOBS (default: the number of CPUs) is the build parallelism.
#
# Sanitizer subsets (the lists ASAN_TARGETS and TSAN_TARGETS below; the ctest regex is built
# from them, and a listed target without tests fails the stage):
# - asan-ubsan: everything that takes input from outside or restores state: the fuzz regression
#   corpus of every harness (telemetry CSV, ISO-8601, TOML config, COF/SHC and .wmm, parameter
#   set files, state files, estimator blobs, policy commands), the unit tests of the daemon's
#   config and its bounded input, log hygiene, the state store with restored-set validation,
#   the estimator blobs, the policy's load validation and the policy runner (command intake,
#   BUSY), and lib/core's and lib/telemetry's unit tests. Left out, by build cost (a cold
#   ASan+UBSan build of the whole unit suite is about 130 more build steps, most of them
#   Eigen-heavy): the numeric unit tests of lib/geo, field, calib and sim and the remaining
#   daemon unit tests, the next to add. Never here: the allocation-counting tests
#   (ASan's allocator is not theirs), the threaded and timing tests (tsan's), the integration
#   tests (processes and DDS; the dev suite runs them).
# - tsan: the daemon's threaded tests: the state store and its writer thread (state_store,
#   state_durability), the SPSC queue, the real-time helpers, the signal handling, the sample
#   loop, the RM3100 source's spinning sample thread, and whole TSan-built magcald processes
#   (magcald_e2e, magcald_coldstart: the state writer thread, kill -9 and resume, DDS in and
#   out, the participant's creation helper thread, beside a TSan-built test process).
#   magcald installs no DDS listener: it polls its readers on the main thread
#   (daemon/app/README.md, "One thread does sample and control work"), so no code of ours runs
#   on Cyclone's threads. Cyclone itself (Debian's libddsc) is not built with TSan: reports
#   inside it are suppressed (tests/tsan.supp says why). Not under TSan: dds_integration_test
#   (its security and namespace tests fork a threaded process, and TSan does not support new
#   threads after such a fork).
# The sanitizer presets compile with -O1 -g1 (line tables are all a report's stack needs; less
# compile time than the dev tree's -O2 -g), warnings not as errors: at -O1 with the sanitizers'
# instrumentation GCC 12 reports -Wformat-truncation where -O2's range analysis proves none
# (policy.cpp's "c%d_%c"); the dev build is the warnings gate.
# A stage fails on a failed test and on any sanitizer report: every process of the stage (also
# a child a test spawns and whose output it keeps) writes its reports to
# build/PRESET/sanitizer-reports/, printed and counted after the tests.
# ccache is used when installed (the sanitizer trees are rebuilt from cache on a repeated run).
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/install-deps.sh
if command -v ccache >/dev/null; then
  export CMAKE_C_COMPILER_LAUNCHER=ccache CMAKE_CXX_COMPILER_LAUNCHER=ccache
  # Paths relative to the tree, so a second checkout (a CI clone) hits the same cache entries.
  export CCACHE_BASEDIR="$PWD" CCACHE_NOHASHDIR=1
fi
jobs=${MAGCAL_JOBS:-$(nproc)}

stage() {
  echo "test.sh: $1 ($(date -u +%H:%M:%S))"
}

# sanitize PRESET REPORTS ENV... -- TARGETS...: build TARGETS in PRESET and run their tests
# (a gtest target's ctest names are "<target>.<Suite>.<Case>", fuzz_NAME_replay's is
# fuzz_regression_NAME) with the environment ENV; fail on a listed target without tests, on a
# failed test, and on any report file in REPORTS (the sanitizers' log_path).
sanitize() {
  local preset=$1 reports=$2
  shift 2
  local envs=()
  while [ "$1" != "--" ]; do
    envs+=("$1")
    shift
  done
  shift
  local targets=("$@") names=() t
  for t in "${targets[@]}"; do
    case $t in
      fuzz_*_replay) t=${t#fuzz_}; names+=("fuzz_regression_${t%_replay}") ;;
      *) names+=("$t\\..*") ;;
    esac
  done
  local regex
  regex="^($(IFS='|'; echo "${names[*]}"))\$"
  stage "$preset: configure, build ${#targets[@]} targets"
  cmake --preset "$preset"
  cmake --build --preset "$preset" -j "$jobs" --target "${targets[@]}"
  local listed missing=()
  listed=$(ctest --preset "$preset" -N -R "$regex")
  for t in "${names[@]}"; do
    grep -Eq "Test +#[0-9]+: ${t}\$" <<<"$listed" || missing+=("${t%\\..*}")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "test.sh: $preset: FAILED: no tests found for ${missing[*]}" >&2
    exit 1
  fi
  stage "$preset: test ($(grep -Ec 'Test +#' <<<"$listed") tests)"
  rm -rf "$reports"
  mkdir -p "$reports"
  local rc=0
  env "${envs[@]}" ctest --preset "$preset" -R "$regex" || rc=$?
  local found
  found=$(find "$reports" -type f | sort)
  if [ -n "$found" ]; then
    echo "test.sh: $preset: FAILED: $(wc -l <<<"$found") sanitizer report file(s):" >&2
    while read -r t; do
      echo "==== $t" >&2
      cat "$t" >&2
    done <<<"$found"
    exit 1
  fi
  if [ "$rc" != 0 ]; then
    echo "test.sh: $preset: FAILED: tests failed (ctest exit $rc)" >&2
    exit "$rc"
  fi
  echo "test.sh: $preset: all tests passed, no sanitizer report"
}

stages=" ${MAGCAL_STAGES:-dev asan-ubsan tsan deploy} "
wanted() { [[ "$stages" == *" $1 "* ]]; }
skipped() { echo "test.sh: $1 stage SKIPPED: not in MAGCAL_STAGES ($stages)"; }

if wanted dev; then
  stage "dev: configure, build, test"
  cmake --preset dev
  cmake --build --preset dev -j "$jobs"
  ctest --preset dev -LE deploy "$@"
else
  skipped dev
fi

# The sanitizer stages (a subset each: see the head of this file). They run before the
# deployment test so that a memory or threading error is reported early.
ASAN_TARGETS=(core_result_test core_time_test core_text_test telemetry_csv_test
  daemon_config_test daemon_config_input_test daemon_log_hygiene_test daemon_state_store_test
  daemon_state_durability_test daemon_estimator_state_test policy_load_validation_test
  policy_runner_test fuzz_telemetry_csv_replay fuzz_iso8601_replay fuzz_daemon_config_replay
  fuzz_coefficient_import_replay fuzz_wmm_reader_replay fuzz_param_set_file_replay
  fuzz_state_store_replay fuzz_estimator_blob_replay fuzz_policy_command_replay)
TSAN_TARGETS=(daemon_state_store_test daemon_state_durability_test daemon_spsc_queue_test
  daemon_realtime_test daemon_signals_test daemon_sample_loop_test daemon_rm3100_source_test
  daemon_magcald_e2e_test daemon_magcald_coldstart_test)
if [ "${MAGCAL_SANITIZERS:-1}" = "0" ]; then
  echo "test.sh: sanitizer stages (asan-ubsan, tsan) SKIPPED: MAGCAL_SANITIZERS=0 was set"
else
  if wanted asan-ubsan; then
    reports=$PWD/build/asan-ubsan/sanitizer-reports
    # ASan and UBSan stop at the first report (UBSan is also built -fno-sanitize-recover).
    sanitize asan-ubsan "$reports" \
      "ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:log_path=$reports/asan" \
      "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1:log_path=$reports/ubsan" \
      -- "${ASAN_TARGETS[@]}"
  else
    skipped asan-ubsan
  fi
  if wanted tsan; then
    reports=$PWD/build/tsan/sanitizer-reports
    sanitize tsan "$reports" \
      "TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/tsan.supp:log_path=$reports/tsan" \
      -- "${TSAN_TARGETS[@]}"
  else
    skipped tsan
  fi
fi

# The deployment test (label deploy) runs alone after the rest: it builds the Debian packages
# (tools/package.sh; ccache serves most of it from the dev build), installs them on a
# debootstrapped Debian 12 root (cached in /var/cache/magcal-deploy) booted with
# systemd-nspawn, and checks the service as a payload computer runs it (tests/deploy/README.md).
# Verbose, so every PASS/FAIL line, or the reason for a skip (no root, no debootstrap), shows.
if wanted deploy; then
  stage "deploy: packages on a booted Debian 12 root"
  ctest --preset dev -L deploy -V
else
  skipped deploy
fi

stage "done"
