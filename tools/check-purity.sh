#!/usr/bin/env bash
# lib/ is pure (design.md): no DDS, threads, sockets, clocks or logging; drivers/ has no DDS.
# Model files are the only I/O in lib/, so <fstream> is allowed only in the field loader and the
# telemetry CSV reader/writer (whose streams are handed in by the caller).
set -euo pipefail
cd "$(dirname "$0")/.."
bad=0
check() {  # check DIR REGEX WHAT
  local hits
  hits=$(grep -rnE "$2" "$1" --include='*.cpp' --include='*.hpp' --include='*.h' || true)
  if [ -n "$hits" ]; then
    echo "purity: $3 in $1:"; echo "$hits"; bad=1
  fi
}
[ -d lib ] && check lib '#include *[<"](dds/|thread>|mutex>|condition_variable>|future>|sys/socket|chrono>|iostream>|ctime>|random_device)' "forbidden include"
[ -d lib ] && check lib '(std::chrono::|system_clock|steady_clock|clock_gettime|gettimeofday|std::random_device|std::cout|std::cerr|\bprintf\()' "clock, logging or entropy"
[ -d drivers ] && check drivers '#include *[<"]dds/' "DDS include"
if [ $bad -ne 0 ]; then exit 1; fi
echo "purity: lib/ and drivers/ are clean"
