#!/usr/bin/env bash
# A fuzzer's smoke run (ctest label "fuzz"): FUZZER SEEDS_DIR SCRATCH_DIR SECONDS [FLAGS...].
# Fails when the seeds are missing (an empty corpus would fuzz nothing useful) or libFuzzer reports anything.
set -euo pipefail
fuzzer="$1" seeds="$2" scratch="$3" seconds="$4"
shift 4
if [ -z "$(ls -A "$seeds" 2>/dev/null)" ]; then
  echo "smoke: no seeds in $seeds (build the fuzz_seeds target)" >&2
  exit 1
fi
rm -rf "$scratch"
mkdir -p "$scratch/corpus" "$scratch/artifacts"
exec "$fuzzer" -max_total_time="$seconds" -rss_limit_mb=2048 -print_final_stats=1 "$@" \
  -artifact_prefix="$scratch/artifacts/" "$scratch/corpus" "$seeds"
