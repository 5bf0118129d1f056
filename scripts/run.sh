#!/usr/bin/env bash
# One command from a fresh Debian machine to a result:
#   scripts/run.sh demo    install what is missing, build, run `beamcal demo`
#   scripts/run.sh test    install what is missing, build, run every test
# The build goes to build/ (Release). Extra arguments go to cmake.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
what=${1:-}
[[ "$what" == "demo" || "$what" == "test" ]] || { echo "usage: scripts/run.sh demo|test" >&2; exit 2; }
shift

"$root/scripts/install_deps.sh"
jobs=$(nproc)
cmake -S "$root" -B "$root/build" -DCMAKE_BUILD_TYPE=Release "$@"
cmake --build "$root/build" -j"$jobs"
case "$what" in
  demo) "$root/build/cli/beamcal" demo ;;
  test) ctest --test-dir "$root/build" --output-on-failure -j"$jobs" ;;
esac
