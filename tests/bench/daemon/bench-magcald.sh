#!/bin/sh
# CPU and RSS of magcald (emulator + simulator, DDS over UDP, no RouDi) at a given sample rate.
# tumbling-leo samples every 2 s of simulated time, so --speed 200 is 100 Hz and 2000 is 1 kHz.
# Usage: [RUNS=3] [RT=1] [HW=1] [SPIN_US=N] [SPIN_ADAPTIVE=1] [SUB_MODES="listener waitset"]
#        [CPU_RATES=""] tests/bench/daemon/bench-magcald.sh BUILD_DIR [SECONDS]   (RUNS=0: CPU only)
# Not a test: it prints figures (user+sys CPU % of one core from /proc/PID/stat, VmRSS/VmHWM).
# SPIN_US / SPIN_ADAPTIVE (below) apply to this part too (the pacing wait spins the same way).
set -eu
build=${1:?build dir}
secs=${2:-10}
exe=$build/daemon/app/magcald
tick=$(getconf CLK_TCK)
spin=${SPIN_US:-0}
adaptive=""  # the key only when asked for (a binary before it refuses unknown keys)
alabel=""
if [ "${SPIN_ADAPTIVE:-0}" = 1 ]; then
    adaptive="spin_adaptive = true"
    alabel=" adaptive"
fi
for rate in ${CPU_RATES-100 1000}; do
    speed=$((rate * 2))
    dir=$(mktemp -d)
    printf '[dds]\ndomain = 211\n[realtime]\nspin_us = %s\n%s\n' "$spin" "$adaptive" > "$dir/c.toml"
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
    echo "rate ${rate} Hz [spin_us ${spin}${alabel}]: cpu ${cpu}% of one core over ${secs} s, VmRSS ${rss} kB, VmHWM ${hwm} kB, load $(cut -d" " -f1 /proc/loadavg)"
    rm -rf "$dir"
done

# --- Latency: emulated DRDY -> published calibrated sample -> a separate subscriber process ---
# magcald runs at --speed 1 with sim.epoch = "now" (the simulation is dated at start-up wall
# clock and the pacing is anchored to it), so a sample's sample_time_unix_ns is the wall-clock
# instant of its emulated DRDY edge (the pacing due time); the scenario is tumbling-leo with
# sample_interval_s = 1/rate. magcald_latency_subscriber (tests/bench/daemon/) takes each
# magcal/calibrated sample and records receive wall clock - sample time, over SECONDS after
# skipping the first 2 s (start-up catch-up burst); it also counts seq gaps and reads
# magcal/status samples_total. In the same run, Cyclone's ddsperf ping/pong (size 100, same
# default UDP loopback transport, own domain) gives the transport's own one-way latency:
# ddsperf reports (t_pong_received - t_ping_sent) / 2 (ddsperf.c process_pong). Set RUNS
# (default 3); each run prints one line per rate and subscriber mode, then the medians.
# SUB_MODES (default "listener waitset"): how the subscriber and ddsperf take the data, like for
# like. listener: in the reader's on_data_available callback on Cyclone's receive thread
# (ddsperf's default: `ping R size 100 listener`, `pong listener`); waitset: in the process's
# own thread woken by a waitset (one more thread wake-up; `ping R size 100 waitset`,
# `pong waitset`). Each mode is its own magcald run and its own ddsperf pair.
# RT=1 runs all four processes (magcald, subscriber, ddsperf ping and pong) under chrt -f 50
# (SCHED_FIFO for every thread, DDS's included; needs root or CAP_SYS_NICE): on a loaded machine
# the normal-priority tails are the scheduler's, not the code's.
# HW=1 measures the hardware path instead: sensor.driver = "rm3100-emulated" (the emulated chip
# in real time behind a CLOCK_MONOTONIC DRDY timerfd; Rm3100Source polls it with the signalfd,
# the edge stamp is mapped to UTC), with adcs/orbit + adcs/housekeeping from a separate
# magcald_adcs_publisher process at 10 Hz. The RM3100's rates are not 100/1000 Hz: TMRC 0x94 at
# CC 200 gives ~147 Hz and TMRC 0x92 at CC 50 ~537 Hz (drivers/README.md), and ddsperf runs at
# the same rates. Here sample_time_unix_ns is the (emulated) DRDY edge itself.
# Each run also prints the platform's timed wake-up floor: magcald_wake_floor (wake_floor.cpp),
# a thread that only sleeps to absolute CLOCK_MONOTONIC deadlines at the same rate and priority,
# so its lateness is what this machine gives any program before magcald's code runs.
# SPIN_US=N sets realtime.spin_us (sleep until N µs before a sample is due, then busy-poll);
# SPIN_ADAPTIVE=1 sets realtime.spin_adaptive (the lead follows the measured wake-ups, <= N).
runs=${RUNS:-3}
hw=${HW:-0}
rates="100 1000"
if [ "$hw" = 1 ]; then
    rates="147 537"
fi
pubexe=$build/tests/integration/daemon/magcald_adcs_publisher
rt=""
if [ "${RT:-0}" = 1 ]; then
    rt="chrt -f 50"
fi
sub=$build/bench/magcald_latency_subscriber
if [ ! -x "$sub" ]; then
    echo "latency: $sub not built (cmake --build $build --target magcald_latency_subscriber)"
    exit 0
fi
src=$(cd "$(dirname "$0")/../../.." && pwd)
results=$(mktemp)
wakeexe=$build/bench/magcald_wake_floor  # tests/bench/daemon/wake_floor.cpp
modes=${SUB_MODES:-listener waitset}
for run in $(seq 1 "$runs"); do
    for rate in $rates; do
      for mode in $modes; do
        dir=$(mktemp -d)
        domain=$((214 + run % 4))
        pubpid=""
        if [ "$hw" = 1 ]; then
            case $rate in
                147) cc=200 tmrc=148 ;;
                *) cc=50 tmrc=146 ;;
            esac
            printf '[dds]\ndomain = %s\n[sensor]\ndriver = "rm3100-emulated"\ncycle_count = %s\ntmrc = %s\n' \
                "$domain" "$cc" "$tmrc" > "$dir/c.toml"
            printf '[realtime]\nspin_us = %s\n%s\n' "$spin" "$adaptive" >> "$dir/c.toml"
            $rt "$pubexe" "$domain" "$((secs + 8))" 10 > /dev/null 2>&1 &
            pubpid=$!
            $rt "$exe" --config "$dir/c.toml" --state-dir "$dir/s" \
                --duration "$((secs + 5))" --no-summary > "$dir/out" 2> "$dir/err" &
        else
            interval=$(echo "$rate" | awk '{printf "%.6f", 1 / $1}')
            sed "s/^sample_interval_s = .*/sample_interval_s = $interval/" \
                "$src/data/scenarios/tumbling-leo.toml" > "$dir/leo.toml"
            printf '[dds]\ndomain = %s\n[sim]\nepoch = "now"\n[realtime]\nspin_us = %s\n%s\n' \
                "$domain" "$spin" "$adaptive" > "$dir/c.toml"
            $rt "$exe" --config "$dir/c.toml" --sim "$dir/leo.toml" --speed 1 --state-dir "$dir/s" \
                --duration "$((secs + 5))" --no-summary > "$dir/out" 2> "$dir/err" &
        fi
        pid=$!
        lat=$($rt "$sub" "$domain" "$secs" 2 "$mode" || true)
        wait "$pid" || true
        if [ -n "$pubpid" ]; then
            kill "$pubpid" 2>/dev/null || true
            wait "$pubpid" 2>/dev/null || true
        fi
        # ddsperf ping/pong at the same rate on another domain of the same transport.
        $rt ddsperf -i $((domain + 4)) -D $((secs + 2)) pong "$mode" > "$dir/pong" 2>&1 &
        ppid=$!
        ping=$($rt ddsperf -i $((domain + 4)) -D "$secs" ping "${rate}Hz" size 100 "$mode" 2>&1 |
            awk '/ 50% / { for (i = 1; i <= NF; i++) { if ($i == "50%") p50 = $(i+1);
                  if ($i == "99%") p99 = $(i+1) } } END { gsub("us", "", p50); gsub("us", "", p99);
                  print p50, p99 }')
        kill "$ppid" 2>/dev/null || true
        wait "$ppid" 2>/dev/null || true
        # The platform's own timed wake-up lateness at the same rate and priority (a thread that
        # only sleeps to absolute deadlines): the floor under any daemon's DRDY->publish p50/p99.
        wake="- - -"
        if [ -x "$wakeexe" ]; then
            wake=$($rt "$wakeexe" "$secs" $((1000000 / rate)) | awk '{print $7, $9, $15}')
        fi
        echo "run $run rate $rate [$mode] load $(cut -d" " -f1 /proc/loadavg): magcald $lat | ddsperf ($mode) one-way p50_us p99_us $ping | wake floor p50_us p99_us stalls_95ms $wake"
        case "$lat" in
            n\ *) echo "$rate $mode $lat DDSPERF $ping WAKE $wake" >> "$results" ;;
            *) echo "  (run left out of the medians; magcald stderr tail:)"; tail -n 3 "$dir/err" ;;
        esac
        rm -rf "$dir"
      done
    done
done
# Medians over the runs (per rate) of p50/p99 and the differences to ddsperf's.
for rate in $rates; do
  for mode in $modes; do
    awk -v r="$rate" -v m="$mode" -v pfx="${rt:+[$rt] }${pubpid:+[hw path] }[spin_us $spin${alabel}] [$mode] " '
        function med(a, n,   i, j, t) { for (i = 1; i <= n; i++) for (j = i + 1; j <= n; j++)
            if (a[j] < a[i]) { t = a[i]; a[i] = a[j]; a[j] = t }
            return n % 2 ? a[(n + 1) / 2] : (a[n / 2] + a[n / 2 + 1]) / 2 }
        $1 == r && $2 == m { n++; for (i = 2; i <= NF; i++) { if ($i == "p50_us") m50[n] = $(i+1);
                  if ($i == "p99_us") m99[n] = $(i+1); if ($i == "seq_gaps") g[n] = $(i+1);
                  if ($i == "received") rc[n] = $(i+1); if ($i == "daemon_samples") ds[n] = $(i+1);
                  if ($i == "DDSPERF") { d50[n] = $(i+1); d99[n] = $(i+2) }
                  if ($i == "WAKE") { w50[n] = $(i+1); w99[n] = $(i+2); ws[n] = $(i+3) } } }
        END { if (n == 0) exit; a = med(m50, n); b = med(m99, n); c = med(d50, n); d = med(d99, n);
              printf "%srate %s Hz, median of %d runs: DRDY->subscriber p50 %.1f us p99 %.1f us; ddsperf one-way p50 %.1f us p99 %.1f us; difference p50 %.1f us p99 %.1f us; seq gaps (median) %s; platform wake-up lateness p50 %s us p99 %s us, >95 ms stalls %s\n",
                     pfx, r, n, a, b, c, d, a - c, b - d, med(g, n), med(w50, n), med(w99, n), med(ws, n) }' "$results"
  done
done
rm -f "$results"
