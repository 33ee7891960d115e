#!/usr/bin/env bash
# Soak of magcald: the simulation (tumbling-leo, auto mode, checkpoints every wall second) for
# SIM_HOURS simulated hours at SPEED x, sampled every INTERVAL_S wall seconds from /proc/PID
# (RSS, CPU time, threads, open fds), magcal/status (one `magcal echo` for the whole run:
# samples, DDS write failures, bus errors, device faults) and the state files' headers
# (generation = completed writes of each record).
# Prints one row per sample, then the verdict. Fails (exit 1) when, after the warm-up (the first
# WARMUP_PCT % of the samples):
#   - RSS grows by more than RSS_BOUND_KIB (default 2048 KiB);
#   - the thread count grows, or the open-fd count by more than 3 (the in-flight writes'
#     temp file and directory, a discovery socket);
#   - a counter that must stay at zero moves: DDS write failures (status samples_lost), bus
#     errors, device faults;
#   - the state directory holds more than its six files plus one in-flight .tmp per record;
#   - no state file was written after the warm-up (writes stopped);
#   - magcald did not run SIM_HOURS simulated hours or did not exit 0.
# Exit 2: not built or a usage error.
#
# Usage: tools/bench/soak.sh [SIM_HOURS] [SPEED]    (defaults 48, 1000: about 3 minutes of wall)
#   BUILD_DIR (default build/dev) holds magcald and magcal (cmake --build --preset dev
#   --target magcald magcal). DDS stays on the loopback interface, on a pid-derived domain.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
build=${BUILD_DIR:-$here/build/dev}
sim_hours=${1:-48}
speed=${2:-1000}
interval_s=${INTERVAL_S:-10}
warmup_pct=${WARMUP_PCT:-20}
rss_bound_kib=${RSS_BOUND_KIB:-2048}
# A sample may catch the state writer with a temp file and the directory open (fsync), and
# Cyclone with a socket of a new participant (the status reader of magcal echo).
fd_slack=3
magcald=$build/daemon/app/magcald
magcal=$build/tools/magcal
for exe in "$magcald" "$magcal"; do
  if [ ! -x "$exe" ]; then
    echo "soak: $exe not built (cmake --build --preset dev --target magcald magcal)" >&2
    exit 2
  fi
done
if ! command -v jq >/dev/null; then
  echo "soak: jq is needed to read magcal/status (apt-get install -y jq)" >&2
  exit 2
fi
case "$sim_hours$speed" in
  *[!0-9.]*) echo "soak: SIM_HOURS and SPEED are numbers, got '$sim_hours' '$speed'" >&2; exit 2 ;;
esac

work=$(mktemp -d /tmp/magcal-soak.XXXXXX)
# Domains 1..19: no test uses them (the suite runs on 20..230), so a soak beside a suite run
# meets no test daemon or operator.
domain=$((1 + $$ % 19))
# One orbit of tumbling-leo is about 94.6 min; --orbits so that the run covers SIM_HOURS.
orbits=$(awk -v h="$sim_hours" 'BEGIN { printf "%.2f", h * 60.0 / 94.6 + 0.05 }')
cat >"$work/dds.xml" <<'EOF'
<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface name="lo"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>30</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery></Domain></CycloneDDS>
EOF
cat >"$work/magcald.toml" <<EOF
[dds]
domain = $domain
config_file = "file://$work/dds.xml"
status_rate_hz = 1.0
[state]
checkpoint_s = 1.0
EOF

echo "soak: $sim_hours simulated hours ($orbits orbits of tumbling-leo) at ${speed}x, sampled every" \
     "${interval_s} s; $(nproc) cores; $(date -u +%Y-%m-%dT%H:%M:%SZ); commit" \
     "$(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo unknown); work dir $work"
"$magcald" --config "$work/magcald.toml" --sim tumbling-leo --speed "$speed" --orbits "$orbits" \
  --state-dir "$work/state" --summary-json "$work/summary.json" >"$work/summary.txt" \
  2>"$work/magcald.log" &
pid=$!
# One observer for the whole run (a participant joining per row would itself grow the daemon's
# discovery state: about 5-7 KiB per join measured): magcal/status at 1 Hz into a file.
"$magcal" echo magcal/status --json --domain "$domain" --dds-config "file://$work/dds.xml" \
  >"$work/status.jsonl" 2>"$work/echo.err" &
echo_pid=$!
trap 'kill "$pid" "$echo_pid" 2>/dev/null || true' EXIT
tick=$(getconf CLK_TCK)

generation() {  # the u64 after "MAGCALST | u16 | u16 | u32" in a state file's header
  if [ -f "$1" ]; then od -An -t u8 -j 16 -N 8 "$1" 2>/dev/null | tr -d ' ' || echo 0; else echo 0; fi
}

rows=()
fmt='%7s %7s %8s %8s %4s %4s %9s %5s %4s %4s %7s %7s %7s %4s %5s\n'
# shellcheck disable=SC2059
printf "$fmt" wall_s sim_h rss_KiB cpu_s thr fds samples lost bus dev g_param g_estim g_cmds tmp files
start=$(date +%s.%N)
while kill -0 "$pid" 2>/dev/null; do
  sleep "$interval_s"
  [ -r "/proc/$pid/stat" ] || break
  rss=$(awk '/^VmRSS:/ { print $2 }' "/proc/$pid/status" 2>/dev/null || echo "")
  [ -n "$rss" ] || break
  # utime and stime: fields 14 and 15, counted after the ")" that ends the command name.
  cpu=$(sed 's/.*) //' "/proc/$pid/stat" | awk -v t="$tick" '{ printf "%.1f", ($12 + $13) / t }')
  thr=$(awk '/^Threads:/ { print $2 }' "/proc/$pid/status")
  fds=$(find "/proc/$pid/fd" -mindepth 1 -maxdepth 1 2>/dev/null | wc -l)
  status=$(tail -n 1 "$work/status.jsonl" 2>/dev/null || true)
  if [ -z "$status" ]; then
    echo "soak: no magcal/status sample yet ($work/echo.err)" >&2
    status='{}'
  fi
  read -r uptime samples lost bus dev <<<"$(jq -r '[.uptime_s // -1, .samples_total // -1,
      .samples_lost // -1, .bus_errors // -1, .device_faults // -1] | @tsv' <<<"$status")"
  sim_h=$(awk -v u="$uptime" -v s="$speed" 'BEGIN { printf "%.2f", u * s / 3600.0 }')
  tmp=$(find "$work/state" -maxdepth 1 -name '*.tmp' 2>/dev/null | wc -l)
  files=$(find "$work/state" -maxdepth 1 -type f 2>/dev/null | wc -l)
  wall=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.0f", b - a }')
  row="$wall $sim_h $rss $cpu $thr $fds $samples $lost $bus $dev \
$(generation "$work/state/params.bin") $(generation "$work/state/estimators.bin") \
$(generation "$work/state/commands.bin") $tmp $files"
  rows+=("$row")
  # shellcheck disable=SC2059,SC2086
  printf "$fmt" $row
done
set +e
wait "$pid"
code=$?
kill "$echo_pid" 2>/dev/null
wait "$echo_pid" 2>/dev/null
set -e
trap - EXIT

fail=0
verdict() { echo "soak: FAIL: $*"; fail=1; }
n=${#rows[@]}
if [ "$n" -lt 5 ]; then
  verdict "only $n samples (the run ended early? see $work/magcald.log)"
else
  w=$((n * warmup_pct / 100))
  read -r -a first <<<"${rows[$w]}"
  read -r -a last <<<"${rows[$((n - 1))]}"
  max_rss=0
  max_thr=0
  max_fds=0
  max_files=0
  max_g=(0 0 0)  # a row may catch a record between its renames (no file: 0)
  for ((i = w; i < n; i++)); do
    read -r -a r <<<"${rows[$i]}"
    ((r[2] > max_rss)) && max_rss=${r[2]}
    ((r[4] > max_thr)) && max_thr=${r[4]}
    ((r[5] > max_fds)) && max_fds=${r[5]}
    ((r[14] > max_files)) && max_files=${r[14]}
    for k in 0 1 2; do
      ((r[10 + k] > max_g[k])) && max_g[k]=${r[10 + k]}
    done
    for k in 7 8 9; do
      if [ "${r[$k]}" != "0" ] && [ "${r[$k]}" != "-1" ]; then
        verdict "row $i: a zero counter moved (lost ${r[7]}, bus ${r[8]}, device ${r[9]})"
        break 2
      fi
    done
  done
  growth=$((max_rss - first[2]))
  echo "soak: after the warm-up (row $w, ${first[1]} sim h): RSS ${first[2]} -> max $max_rss KiB" \
       "(+$growth, bound +$rss_bound_kib), end ${last[2]} KiB; threads ${first[4]} -> max $max_thr;" \
       "fds ${first[5]} -> max $max_fds; state files max $max_files;" \
       "writes after the warm-up: params $((max_g[0] - first[10])), estimators" \
       "$((max_g[1] - first[11])), commands $((max_g[2] - first[12])); CPU ${last[3]} s in ${last[0]} s wall"
  ((growth > rss_bound_kib)) && verdict "RSS grew by $growth KiB after the warm-up (bound $rss_bound_kib)"
  ((max_thr > first[4])) && verdict "threads grew after the warm-up (${first[4]} -> $max_thr)"
  ((max_fds > first[5] + fd_slack)) &&
    verdict "open fds grew after the warm-up (${first[5]} -> $max_fds, slack $fd_slack)"
  ((max_files > 9)) && verdict "the state directory holds $max_files files (6 + at most 3 in-flight .tmp)"
  ((max_g[1] <= first[11])) && verdict "no estimator checkpoint was written after the warm-up"
fi
if [ "$code" != 0 ]; then
  verdict "magcald exited $code (log: $work/magcald.log)"
fi
ran=$(jq -r '.orbits // 0' "$work/summary.json" 2>/dev/null || echo 0)
ran_h=$(jq -r '(.simulated_s // 0) / 3600 * 10 | floor / 10' "$work/summary.json" 2>/dev/null || echo 0)
echo "soak: magcald ran $ran orbits ($ran_h simulated hours), exit $code;" \
     "$(grep -c '^<[0-4]>' "$work/magcald.log" || true) warning/error lines in its log" \
     "(${work}/magcald.log); summary: $(grep -m1 'rejects by reason' "$work/summary.txt" || echo none)"
awk -v r="$ran_h" -v h="$sim_hours" 'BEGIN { exit !(r + 0.05 < h) }' &&
  verdict "ran $ran_h simulated hours, fewer than $sim_hours"
if [ "$fail" = 0 ]; then
  echo "soak: PASS"
  rm -rf "$work"
fi
exit "$fail"
