#!/bin/sh
# Checks that every C++ file of the tree is formatted by .clang-format (exit 1 and the list of
# files otherwise; 77 when clang-format is missing). To fix: tools/check_format.sh --fix
set -eu
src=$(cd "$(dirname "$0")/.." && pwd)
cf=$(command -v clang-format-14 || command -v clang-format || true)
[ -n "$cf" ] || { echo "check_format: clang-format not found (apt install clang-format)"; exit 77; }
cd "$src"
files=$(git ls-files '*.cpp' '*.hpp' 2>/dev/null || find engine algorithms tests tools fuzz samples -name '*.[ch]pp')
if [ "${1:-}" = "--fix" ]; then
  $cf -i $files
  exit 0
fi
bad=""
for f in $files; do
  $cf --dry-run -Werror "$f" >/dev/null 2>&1 || bad="$bad $f"
done
if [ -n "$bad" ]; then
  echo "check_format: not formatted (run tools/check_format.sh --fix):$bad"
  exit 1
fi
echo "check_format: $(echo $files | wc -w) files formatted"
