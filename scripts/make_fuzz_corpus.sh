#!/usr/bin/env bash
# Regenerates the fuzzers' seed corpus fuzz/corpus/{session,result,check,driver}
# (sessions of every kind the simulator, the bench and the tests make, the
# results of every method on them, check reports, the sim driver's answers)
# with fuzz/make_corpus.cc:
#   scripts/make_fuzz_corpus.sh [BUILD]      (default build; configured)
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${1:-$root/build}
cmake --build "$build" -j2 --target make_fuzz_corpus
rm -rf "$root"/fuzz/corpus/{session,result,check,driver}
"$build/fuzz/make_fuzz_corpus" "$root/fuzz/corpus"
