#!/usr/bin/env bash
# DDS latency / throughput, magcal beside Cyclone's ddsperf, same machine, same run.
#   tools/dds/bench-dds.sh [SRC_DIR]       (default: the checkout this script is in)
# 1. builds bench_dds in Release (build/dds-release; tests ON because the top-level
#    CMakeLists adds tests/ (and so tests/bench/) only with MAGCAL_BUILD_TESTS);
# 2. starts iox-roudi with systemd/roudi.toml unless one runs (stops only its own at the end);
# 3. for udp-loopback and shm: ddsperf ping/pong back to back (K256, waitset, 5 s), then
#    bench_dds BM_PingPong (MagCalibrated ping/pong, 2000 round trips, 3 repetitions);
# 4. bench_dds BM_Throughput1kHz (2000 samples at 1 kHz; lost must be 0);
# 5. prints medians and the ratio magcal / ddsperf (median round trip... see note below).
# ddsperf prints one line per second "... 50% Xus 90% ... 99% Yus ..." for its ping; we take the
# median over the seconds of each column. Not a ctest test: timings are never asserted.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
src=${1:-$here}
build=$here/build/dds-release
cmake -S "$src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DMAGCAL_BUILD_TESTS=ON \
      -DMAGCAL_BUILD_BENCHMARKS=ON >/dev/null
cmake --build "$build" -j2 --target bench_dds >/dev/null
bench=$build/bench/bench_dds
tmp=$(mktemp -d)
roudi_pid=""
cleanup() {
  [ -n "$roudi_pid" ] && kill "$roudi_pid" 2>/dev/null && wait "$roudi_pid" 2>/dev/null || true
  rm -rf "$tmp"
}
trap cleanup EXIT
if ! (exec 3<>/dev/null; python3 - <<'PY'
import socket,sys
s=socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
try: s.connect("/tmp/roudi"); sys.exit(0)
except OSError: sys.exit(1)
PY
); then
  iox-roudi -c "$here/systemd/roudi.toml" -l error >"$tmp/roudi.log" 2>&1 &
  roudi_pid=$!
  sleep 1.5
fi
lo='<General><Interfaces><NetworkInterface name="lo"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery><Tracing><Verbosity>severe</Verbosity></Tracing>'
ddsperf_run() {  # ddsperf_run udp|shm DOMAIN -> "p50 p99" in us
  local shm=false; [ "$1" = shm ] && shm=true
  export CYCLONEDDS_URI="<CycloneDDS><Domain id=\"any\">$lo<SharedMemory><Enable>$shm</Enable></SharedMemory></Domain></CycloneDDS>"
  ddsperf -i "$2" -T K256 -D 7 pong waitset >/dev/null 2>&1 &
  local pong=$!
  sleep 0.5
  ddsperf -i "$2" -T K256 -D 5 ping waitset 2>/dev/null >"$tmp/ddsperf-$1.log" || true
  wait $pong 2>/dev/null || true
  unset CYCLONEDDS_URI
  python3 - "$tmp/ddsperf-$1.log" <<'PY'
import re,sys,statistics
p50=[];p99=[]
for l in open(sys.argv[1]):
    m=re.search(r' 50% ([0-9.]+)us .* 99% ([0-9.]+)us', l)
    if m: p50.append(float(m.group(1))); p99.append(float(m.group(2)))
print(f"{statistics.median(p50):.1f} {statistics.median(p99):.1f} {len(p50)}" if p50 else "nan nan 0")
PY
}
echo "=== bench-dds: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load $(cut -d' ' -f1-3 /proc/loadavg)"
read -r d_udp50 d_udp99 d_udpn < <(ddsperf_run udp 193)
read -r d_shm50 d_shm99 d_shmn < <(ddsperf_run shm 194)
"$bench" --benchmark_filter='BM_PingPong|BM_Throughput1kHz' --benchmark_repetitions=3 \
  --benchmark_out="$tmp/bench.json" --benchmark_out_format=json >"$tmp/bench.txt" 2>&1 || true
grep -E '^BM_' "$tmp/bench.txt" || cat "$tmp/bench.txt"
python3 - "$tmp/bench.json" "$d_udp50" "$d_udp99" "$d_shm50" "$d_shm99" "$d_udpn" "$d_shmn" <<'PY'
import json,sys,statistics
j=json.load(open(sys.argv[1]))
d={"udp-loopback":(float(sys.argv[2]),float(sys.argv[3]),sys.argv[6]),"shm":(float(sys.argv[4]),float(sys.argv[5]),sys.argv[7])}
runs={}
for b in j["benchmarks"]:
    if b.get("run_type")!="iteration" or "error_occurred" in b and b["error_occurred"]: continue
    runs.setdefault((b["name"].split("/")[0], b.get("label","")),[]).append(b)
print("\n| transport | magcal RTT p50 / p99 [us] | magcal one-way p50 / p99 [us] | ddsperf ping 50% / 99% [us] (s) | ratio p50 (magcal RTT / ddsperf) | ratio p50 (magcal one-way / ddsperf) |")
print("|---|---|---|---|---|---|")
for label in ("udp-loopback","shm"):
    r=runs.get(("BM_PingPong",label))
    if not r: print(f"| {label} | error/skipped | | {d[label][0]} / {d[label][1]} ({d[label][2]}) | | |"); continue
    m=lambda k: statistics.median(x[k] for x in r)
    dp50,dp99,n=d[label]
    print(f"| {label} | {m('rtt_p50_us'):.1f} / {m('rtt_p99_us'):.1f} | {m('oneway_p50_us'):.1f} / {m('oneway_p99_us'):.1f} | {dp50} / {dp99} ({n}) | {m('rtt_p50_us')/dp50:.2f} | {m('oneway_p50_us')/dp50:.2f} |")
for label in ("udp-loopback","shm"):
    r=runs.get(("BM_Throughput1kHz",label))
    if r: print(f"throughput 1 kHz {label}: lost {[int(x['lost']) for x in r]} of 2000, rate {statistics.median(x['rate_Hz'] for x in r):.1f} Hz")
PY
