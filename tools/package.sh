#!/usr/bin/env bash
# tools/package.sh [--out DIR] [--lintian]
# Builds magcal's Debian packages (debian/, debhelper) and prints the path of every .deb built,
# one per line, on stdout (progress goes to stderr). The CMake build directory build/package is
# reused between runs, so a second run only recompiles what changed.
#   --out DIR   where the .deb files go (default: build/debs in the source tree)
#   --lintian   also run lintian on them and print its output (to stderr); lintian's exit status
#               is this script's (debian/*.lintian-overrides explain every accepted tag)
# Needs the build dependencies of debian/control (tools/install-deps.sh installs them);
# dpkg-checkbuilddeps names any that are missing. MAGCAL_JOBS=N sets the compile jobs (default 2).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=$root/build/debs
run_lintian=0
while [ $# -gt 0 ]; do
  case $1 in
    --out) out=$2; shift 2 ;;
    --lintian) run_lintian=1; shift ;;
    -h|--help) sed -n '2,10s/^# \{0,1\}//p' "$0"; exit 0 ;;
    *) echo "package.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"
out=$(cd "$out" && pwd)
cd "$root"

dpkg-checkbuilddeps >&2
version=$(dpkg-parsechangelog -S Version)
arch=$(dpkg-architecture -qDEB_HOST_ARCH)
packages=$(dh_listpackages)
# Old .deb files of these packages would be reported as built: remove them first.
for p in $packages; do rm -f "$out/${p}_"*.deb; done

export MAGCAL_DEB_DIR=$out
# Two compile jobs by default (a shared 2-core machine); MAGCAL_JOBS=N for more. No -dbgsym
# packages unless MAGCAL_DBGSYM=1: xz-compressing the debug info took minutes per package here,
# and the unstripped binaries stay in build/package for debugging.
dbgsym=noautodbgsym
[ "${MAGCAL_DBGSYM:-0}" = 1 ] && dbgsym=
export DEB_BUILD_OPTIONS="parallel=${MAGCAL_JOBS:-2} $dbgsym ${DEB_BUILD_OPTIONS:-}"
# debian/rules clean removes debhelper's stamps and staging (never build/package, see rules).
debian/rules clean >&2
nice debian/rules binary >&2

debs=()
for p in $packages; do
  for d in "$out/${p}_${version}_${arch}.deb" "$out/${p}_${version}_all.deb"; do
    [ -f "$d" ] && debs+=("$d")
  done
done
if [ ${#debs[@]} -ne "$(wc -w <<<"$packages")" ]; then
  echo "package.sh: expected one .deb per package ($packages) in $out, found: ${debs[*]:-none}" >&2
  exit 1
fi
printf '%s\n' "${debs[@]}"
if [ $run_lintian -eq 1 ]; then
  echo "package.sh: lintian ${debs[*]##*/}" >&2
  lintian --info --display-info --pedantic "${debs[@]}" >&2
fi
