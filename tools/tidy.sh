#!/usr/bin/env bash
# clang-tidy (.clang-tidy) over the C++ sources changed since the commit in .ci/tidy-base, with
# the default build's compile_commands.json (run `cmake --preset default` and build first: the
# generated LCM headers must exist). .ci/run runs it after the main suite. The tree predates
# the check and is not tidied wholesale (each file costs about a compile: a heavy cmd_*.cpp
# 40-60 s on this machine, 12 files 7 min); new and edited code is held to it. Move
# .ci/tidy-base forward (to a commit whose changed files pass) when the list grows long.
#   tools/tidy.sh [FILE...]     the given files, or the changed ones
set -euo pipefail
cd "$(dirname "$0")/.."
[ -f build/compile_commands.json ] || { echo "tidy: no build/compile_commands.json (cmake --preset default)" >&2; exit 2; }
command -v clang-tidy-14 >/dev/null || { echo "tidy: clang-tidy-14 is not installed (tools/install-deps.sh)" >&2; exit 2; }
if [ $# -gt 0 ]; then
  files=("$@")
else
  base=$(cat .ci/tidy-base)
  if ! git cat-file -e "${base}^{commit}" 2>/dev/null; then
    echo "tidy: base commit ${base} (.ci/tidy-base) is not in this clone" >&2
    exit 2
  fi
  mapfile -t files < <(git diff --name-only --diff-filter=AM "${base}" -- 'src/*.cpp' 'tests/*.cpp' 'tools/*.cpp')
fi
[ ${#files[@]} -gt 0 ] || { echo "tidy: no changed C++ sources"; exit 0; }
echo "tidy: ${#files[@]} file(s): ${files[*]}"
# One clang-tidy per file, two at a time (2 cores; xargs exits non-zero if any file fails).
# clang-tidy's "N warnings generated" lines are the headers' suppressed ones: not shown.
printf '%s\0' "${files[@]}" |
  xargs -0 -P "${MAGLOC_TIDY_JOBS:-2}" -n 1 clang-tidy-14 -p build --quiet --warnings-as-errors='*' \
  2> >(grep -v ' warnings generated\.$' >&2)
echo "tidy: clean"
