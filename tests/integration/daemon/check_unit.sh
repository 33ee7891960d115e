#!/usr/bin/env bash
# Checks a configured systemd unit the way CI must (platform-notes §0.7, §5):
#   check_unit.sh verify   UNIT [OTHER_UNIT...] -- EXECUTABLE
#       `systemd-analyze verify` must print NOTHING (it exits 0 on bad values such as
#       Type=notifyy, so the output is the verdict). verify needs ExecStart's binary to exist,
#       so each unit is copied with its ExecStart binary replaced by EXECUTABLE (arguments kept).
#   check_unit.sh security UNIT MAX -- EXECUTABLE
#       `systemd-analyze security --offline=yes` overall exposure must be <= MAX.
set -euo pipefail
mode=$1; shift
units=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do units+=("$1"); shift; done
[ "${1:-}" = "--" ] || { echo "usage: $0 verify|security UNIT... -- EXECUTABLE" >&2; exit 2; }
exe=$2
command -v systemd-analyze >/dev/null || { echo "systemd-analyze not installed" >&2; exit 1; }
[ -x "$exe" ] || { echo "not executable: $exe" >&2; exit 1; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
copy() {  # copy UNIT into $work with ExecStart's binary replaced
  local dst="$work/$(basename "$1")"
  sed -E "s#^(ExecStart=)[^ ]+#\\1${exe}#" "$1" > "$dst"
  grep -q "^ExecStart=${exe}" "$dst" || { echo "no ExecStart= in $1" >&2; exit 1; }
  echo "$dst"
}

case $mode in
  verify)
    copies=()
    for u in "${units[@]}"; do copies+=("$(copy "$u")"); done
    out=$(cd "$work" && systemd-analyze verify "${copies[@]}" 2>&1) || true
    if [ -n "$out" ]; then
      echo "systemd-analyze verify printed (any output is a failure):"; echo "$out"; exit 1
    fi
    echo "systemd-analyze verify: clean (${units[*]})"
    ;;
  security)
    max=${units[1]}
    u=$(copy "${units[0]}")
    out=$(cd "$work" && systemd-analyze security --offline=yes "$u" 2>&1) || true
    line=$(grep -E 'Overall exposure level for' <<<"$out" || true)
    [ -n "$line" ] || { echo "no exposure line in:"; echo "$out"; exit 1; }
    level=$(sed -E 's/.*: ([0-9]+\.[0-9]+).*/\1/' <<<"$line")
    echo "$line"
    if awk -v l="$level" -v m="$max" 'BEGIN { exit !(l <= m) }'; then
      echo "exposure $level <= $max: ok"
    else
      echo "$out" | grep -E '^✗' || true
      echo "exposure $level > $max: FAIL"; exit 1
    fi
    ;;
  *) echo "unknown mode $mode" >&2; exit 2 ;;
esac
