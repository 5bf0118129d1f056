#!/usr/bin/env bash
# Writes a large session (docs/RELIABILITY.md, "Size"):
#   scripts/make_large_session.sh points|edges N SEED OUT [BUILD]
# The generator (scripts/make_large_session.cc) is compiled against the
# libraries of an existing Release build (default build-rel; build it first:
# cmake --build build-rel --target beamcal).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
[[ $# -ge 4 ]] || { echo "usage: scripts/make_large_session.sh points|edges N SEED OUT [BUILD]" >&2; exit 2; }
build=$(cd "${5:-$root/build-rel}" && pwd)
bin="$build/make_large_session"
# The beamcal program's link line has every library the generator needs.
link="$build/cli/CMakeFiles/beamcal.dir/link.txt"
[[ -f "$link" ]] || { echo "no Release build in $build (its cli/ link line is missing)" >&2; exit 2; }
if [[ ! -x "$bin" || "$root/scripts/make_large_session.cc" -nt "$bin" ]]; then
  libs=$(tr ' ' '\n' <"$link" | grep -E '\.(a|so)(\.[0-9.]+)?$|^-l' |
         sed "s|^\.\./|$build/|" | tr '\n' ' ')
  # shellcheck disable=SC2086
  c++ -O2 -std=c++17 -DNDEBUG -I"$root" -isystem /usr/include/eigen3 \
    "$root/scripts/make_large_session.cc" -o "$bin" $libs
fi
"$bin" "$1" "$2" "$3" "$4"
