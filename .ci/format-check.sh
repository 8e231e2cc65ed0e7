#!/usr/bin/env bash
# CI gate: every C/C++ source of the project is formatted by .clang-format
# (clang-format 14, Debian 12's). Prints the files that differ and how to fix them.
set -euo pipefail
cd "$(dirname "$0")/.."
fmt=${CLANG_FORMAT:-clang-format}
mapfile -t files < <(git ls-files '*.cpp' '*.hpp' '*.h' '*.c')
bad=()
for f in "${files[@]}"; do
  if ! "$fmt" --dry-run --Werror "$f" >/dev/null 2>&1; then
    bad+=("$f")
  fi
done
if ((${#bad[@]})); then
  printf 'not formatted: %s\n' "${bad[@]}"
  echo "format-check: ${#bad[@]} of ${#files[@]} files differ from .clang-format;" \
       "run: clang-format -i \$(git ls-files '*.cpp' '*.hpp' '*.h' '*.c')"
  exit 1
fi
echo "format-check: ${#files[@]} files formatted"
