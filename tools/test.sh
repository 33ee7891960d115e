#!/usr/bin/env bash
# The whole test suite from a fresh Debian 12 machine: install packages, configure, build, test
# (preset dev); with MAGCAL_SANITIZERS=1 also the sanitizer runs (asan-ubsan, tsan) on the subsets below.
#
#   tools/test.sh [CTEST_ARGS...]   arguments go to the dev suite's ctest only
#
# Environment: MAGCAL_SANITIZERS=1 adds the sanitizer runs (default: the dev suite alone);
# MAGCAL_JOBS (default: the number of CPUs) is the build parallelism.
#
# Sanitizer subsets, chosen by their measured cost (tests/fuzz/README.md, "Sanitizers in CI"):
# - asan-ubsan: the unit tests of lib/ (core, geo, field, calib, sim, telemetry), the fuzz
#   regression corpus (every harness: the parsers of files, commands and state) and the
#   state store; ASan aborts on the first report, UBSan too (-fno-sanitize-recover).
# - tsan: the daemon's threaded tests: the state store and its writer thread, the SPSC queue
#   between the DDS listener threads and the sample thread, the real-time helpers, and the
#   RM3100 source's spinning sample thread.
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

stage "dev: configure, build, test"
cmake --preset dev
cmake --build --preset dev -j "$jobs"
ctest --preset dev -LE deploy "$@"

# The deployment test (label deploy) runs alone after the rest: it builds the Debian packages
# (tools/package.sh; ccache serves most of it from the dev build), installs them on a
# debootstrapped Debian 12 root (cached in /var/cache/magcal-deploy) booted with
# systemd-nspawn, and checks the service as a payload computer runs it (tests/deploy/README.md).
# Verbose, so every PASS/FAIL line, or the reason for a skip (no root, no debootstrap), shows.
stage "deploy: packages on a booted Debian 12 root"
ctest --preset dev -L deploy -V

# The sanitizer stages are opt-in until their build time and results are measured on the CI
# machine (tests/fuzz/README.md, "Sanitizers in CI").
if [ "${MAGCAL_SANITIZERS:-0}" != "1" ]; then
  echo "test.sh: sanitizer runs (asan-ubsan, tsan) not requested; MAGCAL_SANITIZERS=1 runs them"
  exit 0
fi

ASAN_TARGETS=(core_result_test core_time_test geo_test field_reference_test
  field_magnitude_test field_catalogue_test field_import_test field_one_pass_test calib_test
  calib_sgd_loss_test calib_rls_hk_test sim_test sim_field_test telemetry_csv_test
  daemon_state_store_test fuzz_telemetry_csv_replay fuzz_iso8601_replay
  fuzz_daemon_config_replay fuzz_coefficient_import_replay fuzz_wmm_reader_replay
  fuzz_param_set_file_replay fuzz_state_store_replay fuzz_estimator_blob_replay
  fuzz_policy_command_replay)
# ctest names: gtest cases are "<target>.<Suite>.<Case>", the corpus replays fuzz_regression_*.
# The allocation-counting tests (*_alloc_test) are left out: ASan's allocator is not theirs.
ASAN_TESTS='^(core_result_test|core_time_test|geo_test|field_reference_test|field_magnitude_test|field_catalogue_test|field_import_test|field_one_pass_test|calib_test|calib_sgd_loss_test|calib_rls_hk_test|sim_test|sim_field_test|telemetry_csv_test|daemon_state_store_test)\.|^fuzz_regression_'
TSAN_TARGETS=(daemon_state_store_test daemon_spsc_queue_test daemon_realtime_test
  daemon_rm3100_source_test)
TSAN_TESTS='^(daemon_state_store_test|daemon_spsc_queue_test|daemon_realtime_test|daemon_rm3100_source_test)\.'

stage "asan-ubsan: configure, build ${#ASAN_TARGETS[@]} targets, test"
cmake --preset asan-ubsan
cmake --build --preset asan-ubsan -j "$jobs" --target "${ASAN_TARGETS[@]}"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --preset asan-ubsan -R "$ASAN_TESTS"

stage "tsan: configure, build ${#TSAN_TARGETS[@]} targets, test"
cmake --preset tsan
cmake --build --preset tsan -j "$jobs" --target "${TSAN_TARGETS[@]}"
TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 ctest --preset tsan -R "$TSAN_TESTS"
stage "done"
