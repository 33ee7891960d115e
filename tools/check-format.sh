#!/usr/bin/env bash
# Fails (exit 1) if any C/C++ file of the source tree differs from .clang-format. Fix with:
#   tools/check-format.sh --fix
# The files are found by walking the tree, not by asking git, so the check works the same in a
# checkout, a release tarball or a Debian source package (no .git). Skipped: .git, data/, the
# build trees the presets and .gitignore name (build/, build-*/, out/), .cache/, and any other
# directory holding a CMakeCache.txt (a build tree under another name).
set -euo pipefail
cd "$(dirname "$0")/.."

prune=(-path ./.git -o -path ./data -o -path ./build -o -path './build-*' -o -path ./out -o
  -path ./.cache)
while IFS= read -r cache; do
  prune+=(-o -path "$(dirname "$cache")")
done < <(find . \( "${prune[@]}" \) -prune -o -name CMakeCache.txt -type f -print)

mapfile -t files < <(find . \( "${prune[@]}" \) -prune -o -type f \
  \( -name '*.cpp' -o -name '*.hpp' -o -name '*.h' -o -name '*.cc' \) -print | sed 's|^\./||' |
  LC_ALL=C sort)
if [ ${#files[@]} -eq 0 ]; then
  echo "check-format: no C/C++ files found under $(pwd)" >&2
  exit 1
fi
if ! command -v clang-format >/dev/null; then
  echo "check-format: clang-format not found (Debian: apt-get install clang-format)" >&2
  exit 1
fi
if [ "${1:-}" = "--fix" ]; then
  clang-format -i "${files[@]}"
  echo "check-format: formatted ${#files[@]} files"
  exit 0
fi
log=$(mktemp)
trap 'rm -f "$log"' EXIT
if ! clang-format --dry-run --Werror "${files[@]}" 2>"$log"; then
  grep -E '^[^ ].*: (error|warning):' "$log" | cut -d: -f1 | sort -u | sed 's/^/unformatted: /'
  echo "check-format: run tools/check-format.sh --fix" >&2
  exit 1
fi
echo "check-format: ${#files[@]} files formatted correctly"
