#!/usr/bin/env bash
# check_man_pages.sh MAN_DIR: the help2man pages magcal.1 and magcald.8 (man/CMakeLists.txt)
# exist, carry the sections the packages promise, and name no file the packages do not install.
set -uo pipefail
dir=$1
bad=0
need() {  # need FILE REGEX WHAT
  if grep -qE "$2" "$1"; then echo "ok: $(basename "$1") has $3"; else echo "FAIL: $(basename "$1") lacks $3"; bad=1; fi
}
for page in magcal.1 magcald.8; do
  [ -s "$dir/$page" ] || { echo "FAIL: $dir/$page missing or empty"; exit 1; }
  need "$dir/$page" '^\.SH "?EXIT STATUS' "an EXIT STATUS section"
  need "$dir/$page" '^\.SH "?FILES' "a FILES section"
  hits=$(grep -nE 'source tree|README|design\.md|/work/|build/dev|data/wmm|data/scenarios' "$dir/$page" || true)
  if [ -n "$hits" ]; then
    echo "FAIL: $page names files the packages do not install:"; echo "$hits"; bad=1
  else
    echo "ok: $page names only installed files"
  fi
done
need "$dir/magcal.1" 'doctor' "the doctor sub-command"
need "$dir/magcald.8" '^\.B 69' "exit code 69 (hardware)"
need "$dir/magcald.8" '^\.B 78' "exit code 78 (configuration)"
need "$dir/magcald.8" 'magcald-sim\.toml' "the simulation configuration"
exit $bad
