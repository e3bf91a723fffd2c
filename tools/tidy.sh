#!/usr/bin/env bash
# clang-tidy (.clang-tidy) over the C++ sources changed since the commit in .ci/format-base, with
# the default build's compile_commands.json (run `cmake --preset default` first). Not part of
# .ci/run: each file costs about a compile (minutes for a large change on 2 cores).
#   tools/tidy.sh [FILE...]     the given files, or the changed ones
set -euo pipefail
cd "$(dirname "$0")/.."
[ -f build/compile_commands.json ] || { echo "tidy: no build/compile_commands.json (cmake --preset default)" >&2; exit 2; }
if [ $# -gt 0 ]; then
  files=("$@")
else
  mapfile -t files < <(git diff --name-only --diff-filter=AM "$(cat .ci/format-base)" -- 'src/*.cpp' 'tests/*.cpp' 'tools/*.cpp')
fi
[ ${#files[@]} -gt 0 ] || { echo "tidy: no changed C++ sources"; exit 0; }
echo "tidy: ${#files[@]} file(s)"
clang-tidy-14 -p build --quiet --warnings-as-errors='*' "${files[@]}"
