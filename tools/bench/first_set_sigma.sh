#!/usr/bin/env bash
# Is the σ of a cold start's first set honest? magcald --sim boom-cold for ORBITS orbits (default
# 1.3: the bootstrap's first set is active one orbit in, and nothing has replaced it yet) over
# seeds 1..RUNS (default 24), each on the loopback interface in its own DDS domain and a fresh
# state directory. Prints, per run, the active set's version and estimator and every parameter's
# error against the scenario's truth over its published 1σ (--summary-json: parameters.
# active_at_end against parameters.truth_at_end), then over all runs: the mean z², the count
# beyond 2σ and 3σ, and the largest |z|.
#
# Usage: tools/bench/first_set_sigma.sh [RUNS] [ORBITS]
#   BUILD_DIR (default build/dev) holds magcald (cmake --build --preset dev --target magcald).
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
build=${BUILD_DIR:-$here/build/dev}
runs=${1:-24}
orbits=${2:-1.3}
magcald=$build/daemon/app/magcald
[ -x "$magcald" ] || { echo "first_set_sigma: $magcald not built" >&2; exit 2; }
case "$runs" in '' | *[!0-9]*) echo "first_set_sigma: RUNS must be a whole number, got '$runs'" >&2; exit 2 ;; esac
if [ "$runs" -lt 1 ] || [ "$runs" -gt 30 ]; then
  echo "first_set_sigma: RUNS must be 1-30 (one DDS domain each), got $runs" >&2
  exit 2
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export CYCLONEDDS_URI='<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface name="lo"/></Interfaces><AllowMulticast>false</AllowMulticast></General></Domain></CycloneDDS>'
for seed in $(seq 1 "$runs"); do
  printf '[dds]\ndomain = %d\n[sim]\nseed = %d\n' $((200 + seed)) "$seed" > "$work/c$seed.toml"
  if ! "$magcald" --config "$work/c$seed.toml" --state-dir "$work/s$seed" --sim boom-cold \
      --orbits "$orbits" --speed 100000 --no-summary --summary-json "$work/sum$seed.json" \
      > /dev/null 2> "$work/err$seed.txt"; then
    echo "first_set_sigma: seed $seed: magcald failed:" >&2
    tail -5 "$work/err$seed.txt" >&2
    exit 1
  fi
done
python3 - "$work" "$runs" <<'EOF'
import json, sys
work, runs = sys.argv[1], int(sys.argv[2])
zs = []
for seed in range(1, runs + 1):
    s = json.load(open(f'{work}/sum{seed}.json'))
    a = s['parameters']['active_at_end']
    truth = {p['name']: p['value'] for p in s['parameters']['truth_at_end']['parameters']}
    row = []
    for p in a['parameters']:
        if p.get('sigma'):
            z = (p['value'] - truth[p['name']]) / p['sigma']
            zs.append(z)
            row.append(f"{p['name']}:{z:+.1f}")
    print(f"seed {seed}: v{a['version']} {a.get('estimator')} " + ' '.join(row))
if not zs:
    sys.exit('first_set_sigma: no parameter carried a σ')
n = len(zs)
print(f"{runs} runs, {n} values: mean z² {sum(z * z for z in zs) / n:.2f}, "
      f"beyond 2σ {sum(abs(z) > 2 for z in zs)} ({100 * sum(abs(z) > 2 for z in zs) / n:.1f} %), "
      f"beyond 3σ {sum(abs(z) > 3 for z in zs)} ({100 * sum(abs(z) > 3 for z in zs) / n:.1f} %), "
      f"largest |z| {max(abs(z) for z in zs):.1f}")
EOF
