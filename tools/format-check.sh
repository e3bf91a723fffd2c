#!/usr/bin/env bash
# Format check (clang-format-14, .clang-format): every C++ line changed since the commit in
# .ci/format-base must be formatted. The tree predates the check and is not reformatted
# wholesale (that would churn every file); new and edited code is held to the format.
#   tools/format-check.sh          report the lines that are not formatted (exit 1 if any)
#   tools/format-check.sh --fix    reformat those lines in place
set -euo pipefail
cd "$(dirname "$0")/.."
base=$(cat .ci/format-base)
if ! git cat-file -e "${base}^{commit}" 2>/dev/null; then
  echo "format-check: base commit ${base} (.ci/format-base) is not in this clone" >&2
  exit 2
fi
command -v clang-format-diff-14 >/dev/null || { echo "format-check: clang-format-14 is not installed (tools/install-deps.sh)" >&2; exit 2; }
paths=(-- '*.cpp' '*.h' ':!lcm/**')
if [ "${1:-}" = "--fix" ]; then
  git diff -U0 --no-color "${base}" "${paths[@]}" | clang-format-diff-14 -p1 -i
  echo "format-check: reformatted the changed lines"
  exit 0
fi
out=$(git diff -U0 --no-color "${base}" "${paths[@]}" | clang-format-diff-14 -p1 || true)
if [ -n "${out}" ]; then
  printf '%s\n' "${out}"
  echo "format-check: the lines above are not formatted (.clang-format); run tools/format-check.sh --fix" >&2
  exit 1
fi
echo "format-check: every C++ line changed since ${base:0:7} is formatted"
