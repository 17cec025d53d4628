#!/usr/bin/env bash
# The README's test command: install what is missing, build, run the whole test suite.
#
# A failed test whose processes talk secured DDS (labels dds, security, faults, topology) gets
# one second run: Fast DDS 2.9 left a pair of secured participants on one host unauthenticated
# now and then (docs/known-issues.md; worked around by unicast discovery, none seen since), and
# a test then fails on a timeout whatever the code under test does. Any other failure, or a
# second failure, fails the suite.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${OCTCAL_BUILD_DIR:-$root/build}"
"$root/tools/build.sh"
jobs="$(nproc)"

run_suite() {
  (
    cd "$build"
    ctest --output-on-failure -j"$jobs" "$@" && exit 0
    failed_log=Testing/Temporary/LastTestsFailed.log
    [ -s "$failed_log" ] || exit 1
    retryable="$(ctest -N -L 'dds|security|faults|topology' | sed -n 's/^ *Test *#[0-9]*: //p')"
    while IFS=: read -r _ name; do
      if ! grep -qxF "$name" <<<"$retryable"; then
        echo "run-tests: $name failed (not a secured-DDS test: no second run)" >&2
        exit 1
      fi
    done <"$failed_log"
    echo "run-tests: second run of the failed secured-DDS tests:" >&2
    cut -d: -f2- "$failed_log" | sed 's/^/  /' >&2
    ctest --output-on-failure -j"$jobs" --rerun-failed
  )
}
run_suite "$@"

# The fuzzers' smoke runs (docs/fuzzing.md): a second build, by clang, of only the fuzzers and
# the libraries they use, then each fuzzer for OCTCAL_FUZZ_SMOKE_SECONDS (ctest label "fuzz").
# OCTCAL_FUZZ_SMOKE=0 leaves them out.
if [ "${OCTCAL_FUZZ_SMOKE:-1}" = 0 ]; then
  echo "run-tests: fuzz smoke runs left out (OCTCAL_FUZZ_SMOKE=0)" >&2
  exit 0
fi
fuzz_build="${OCTCAL_FUZZ_BUILD_DIR:-$root/build-fuzz}"
CC=clang CXX=clang++ cmake -S "$root" -B "$fuzz_build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DOCTCAL_FUZZ=ON \
  -DOCTCAL_BUILD_TESTS=OFF -DOCTCAL_FUZZ_SMOKE_SECONDS="${OCTCAL_FUZZ_SMOKE_SECONDS:-20}" >/dev/null
cmake --build "$fuzz_build" -j"$jobs" --target fuzzers
cd "$fuzz_build"
ctest --output-on-failure -L fuzz
