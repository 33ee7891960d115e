#!/bin/sh
# CPU and RSS of magcald (emulator + simulator, DDS over UDP, no RouDi) at a given sample rate.
# tumbling-leo samples every 2 s of simulated time, so --speed 200 is 100 Hz and 2000 is 1 kHz.
# Usage: tests/bench/daemon/bench-magcald.sh BUILD_DIR [SECONDS]
# Not a test: it prints figures (user+sys CPU % of one core from /proc/PID/stat, VmRSS/VmHWM).
set -eu
build=${1:?build dir}
secs=${2:-10}
exe=$build/daemon/app/magcald
tick=$(getconf CLK_TCK)
for rate in 100 1000; do
    speed=$((rate * 2))
    dir=$(mktemp -d)
    printf '[dds]\ndomain = 211\n' > "$dir/c.toml"
    "$exe" --config "$dir/c.toml" --sim tumbling-leo --speed "$speed" --state-dir "$dir/s" \
        --duration "$((secs + 1))" --no-summary > "$dir/out" 2> "$dir/err" &
    pid=$!
    sleep 1  # start-up (model load, DDS discovery) is not the steady state
    t0=$(awk '{print $14 + $15}' "/proc/$pid/stat")
    sleep "$secs"
    t1=$(awk '{print $14 + $15}' "/proc/$pid/stat")
    rss=$(awk '/VmRSS/ {print $2}' "/proc/$pid/status")
    hwm=$(awk '/VmHWM/ {print $2}' "/proc/$pid/status")
    wait "$pid" || true
    cpu=$(echo "$t0 $t1 $tick $secs" | awk '{printf "%.2f", 100 * ($2 - $1) / $3 / $4}')
    echo "rate ${rate} Hz: cpu ${cpu}% of one core over ${secs} s, VmRSS ${rss} kB, VmHWM ${hwm} kB"
    rm -rf "$dir"
done
