#!/usr/bin/env bash
# DDS latency and 1 kHz loss benchmark: magcal (bench_dds, MagCalibrated 160 B) beside Cyclone's
# own ddsperf ping/pong (K256, 256 B), same machine, same run. Not a ctest test: timings are
# never asserted.
#   tests/bench/dds/bench-dds.sh [BUILD_DIR]     (default build/dds; bench_dds must be built:
#                                                 cmake --build build/dds -j2 --target bench_dds)
# Env: REPS (default 3) repetitions of every bench_dds case.
# 1. starts iox-roudi with systemd/roudi.toml unless one runs (stops only its own at the end);
# 2. per transport (udp-loopback, shm): ddsperf pong + ping waitset for 5 s, then bench_dds
#    BM_PingPong (2000 back-to-back round trips, REPS times);
# 3. bench_dds BM_Throughput1kHz: 10 000 samples at 1 kHz to a sink process that counts seq gaps
#    and measures publish -> take latency (CLOCK_MONOTONIC stamps), REPS times per transport;
# 4. prints a Markdown table: medians over the repetitions, and the ratio magcal / ddsperf of
#    the one-way latency. ddsperf's ping reports (t_pong_received - t_ping_sent) / 2
#    (ddsperf.c process_pong), so it is compared with BM_PingPong's round trip / 2.
set -euo pipefail
here=$(cd "$(dirname "$0")/../../.." && pwd)
build=${1:-$here/build/dds}
reps=${REPS:-3}
bench=$build/bench/bench_dds
[ -x "$bench" ] || { echo "bench-dds: $bench not built" >&2; exit 1; }
tmp=$(mktemp -d)
roudi_pid=""
cleanup() {
  if [ -n "$roudi_pid" ]; then kill "$roudi_pid" 2>/dev/null || true; wait "$roudi_pid" 2>/dev/null || true; fi
  rm -rf "$tmp"
}
trap cleanup EXIT
roudi_alive() {
  python3 -c 'import socket,sys
s=socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
try: s.connect("/tmp/roudi")
except OSError: sys.exit(1)'
}
if roudi_alive; then
  echo "bench-dds: using the RouDi that is already running"
else
  iox-roudi -c "$here/systemd/roudi.toml" -l error >"$tmp/roudi.log" 2>&1 &
  roudi_pid=$!
  for _ in $(seq 50); do roudi_alive && break; sleep 0.1; done
fi
lo='<General><Interfaces><NetworkInterface name="lo"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery><Tracing><Verbosity>severe</Verbosity></Tracing>'
ddsperf_run() {  # ddsperf_run udp|shm DOMAIN -> "p50 p99 seconds" (us), medians over the seconds
  local shm=false; [ "$1" = shm ] && shm=true
  local uri="<CycloneDDS><Domain id=\"any\">$lo<SharedMemory><Enable>$shm</Enable></SharedMemory></Domain></CycloneDDS>"
  CYCLONEDDS_URI=$uri ddsperf -i "$2" -T K256 -D 7 pong waitset >/dev/null 2>&1 &
  local pong=$!
  sleep 0.5
  CYCLONEDDS_URI=$uri ddsperf -i "$2" -T K256 -D 5 ping waitset >"$tmp/ddsperf-$1.log" 2>/dev/null || true
  wait $pong 2>/dev/null || true
  python3 - "$tmp/ddsperf-$1.log" <<'PY'
import re, sys, statistics
p50 = []; p99 = []
for l in open(sys.argv[1]):
    m = re.search(r' 50% ([0-9.]+)us .* 99% ([0-9.]+)us', l)
    if m: p50.append(float(m.group(1))); p99.append(float(m.group(2)))
print(f"{statistics.median(p50):.1f} {statistics.median(p99):.1f} {len(p50)}" if p50 else "nan nan 0")
PY
}
echo "=== bench-dds $(date -u +%FT%TZ): $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load $(cut -d' ' -f1-3 /proc/loadavg)"
read -r d_udp50 d_udp99 d_udpn < <(ddsperf_run udp 193)
"$bench" --benchmark_filter='BM_PingPong/0' --benchmark_repetitions="$reps" \
  --benchmark_out="$tmp/pp-udp.json" --benchmark_out_format=json >"$tmp/pp-udp.txt" 2>&1 || true
read -r d_shm50 d_shm99 d_shmn < <(ddsperf_run shm 194)
"$bench" --benchmark_filter='BM_PingPong/1' --benchmark_repetitions="$reps" \
  --benchmark_out="$tmp/pp-shm.json" --benchmark_out_format=json >"$tmp/pp-shm.txt" 2>&1 || true
"$bench" --benchmark_filter='BM_Throughput1kHz' --benchmark_repetitions="$reps" \
  --benchmark_out="$tmp/tp.json" --benchmark_out_format=json >"$tmp/tp.txt" 2>&1 || true
grep -hE '^BM_.*iterations' "$tmp/pp-udp.txt" "$tmp/pp-shm.txt" "$tmp/tp.txt" || cat "$tmp"/*.txt
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
python3 - "$tmp" "$d_udp50" "$d_udp99" "$d_udpn" "$d_shm50" "$d_shm99" "$d_shmn" <<'PY'
import json, sys, statistics, os
tmp = sys.argv[1]
dp = {"udp-loopback": tuple(sys.argv[2:5]), "shm": tuple(sys.argv[5:8])}
runs = {}
for f in ("pp-udp.json", "pp-shm.json", "tp.json"):
    p = os.path.join(tmp, f)
    if not os.path.exists(p): continue
    for b in json.load(open(p))["benchmarks"]:
        if b.get("run_type") != "iteration" or b.get("error_occurred"): continue
        runs.setdefault((b["name"].split("/")[0], b.get("label", "")), []).append(b)
med = lambda r, k: statistics.median(x[k] for x in r)
print("\n| transport | magcal RTT p50 / p99 [µs] | magcal RTT/2 p50 / p99 [µs] | ddsperf ping (RTT/2) 50% / 99% [µs] | ratio p50 magcal / ddsperf | magcal 1 kHz publish→take p50 / p99 [µs] |")
print("|---|---|---|---|---|---|")
for label in ("udp-loopback", "shm"):
    r = runs.get(("BM_PingPong", label)); t = runs.get(("BM_Throughput1kHz", label))
    d50, d99, n = dp[label]
    tp = f"{med(t,'oneway_p50_us'):.1f} / {med(t,'oneway_p99_us'):.1f}" if t else "n/a"
    if not r:
        print(f"| {label} | error/skipped | | {d50} / {d99} ({n} s) | | {tp} |"); continue
    ratio = med(r, 'oneway_p50_us') / float(d50) if d50 != "nan" else float("nan")
    print(f"| {label} | {med(r,'rtt_p50_us'):.1f} / {med(r,'rtt_p99_us'):.1f} | {med(r,'oneway_p50_us'):.1f} / {med(r,'oneway_p99_us'):.1f} | {d50} / {d99} ({n} s) | {ratio:.2f} | {tp} |")
for label in ("udp-loopback", "shm"):
    t = runs.get(("BM_Throughput1kHz", label))
    if t:
        print(f"1 kHz {label}: lost {[int(x['lost']) for x in t]} of 10000 per run "
              f"(gaps {[int(x['gaps']) for x in t]}, max gap {[int(x['max_gap']) for x in t]}), "
              f"rate {med(t,'rate_Hz'):.1f} Hz")
PY
