#!/usr/bin/env bash
# Soak test of the distributed pipeline's start-up and calibration mode (issue #18): N times in a
# row, the five services of deploy/run-pipeline.sh at tiny size, the distortion service in
# calibration mode (3 slides), and `octcal calibrate --live --trajectory 1` started at once, with
# no wait for discovery. A run "stalls" when the calibration is not complete within
# OCTCAL_SOAK_TIMEOUT s (default 180). After each run every service gets SIGINT and must end
# within 12 s (their stop watchdog ends a blocked one after 10 s, exit code 3); the script counts
# those that needed the watchdog or a SIGKILL, and the Fast DDS files left in /dev/shm.
#
# Usage: tools/soak.sh N [OUT_DIR]      (builds nothing: run it after a build; heavy: use the
# CPU lock). Environment: OCTCAL_BUILD_DIR, OCTCAL_SOAK_DOMAIN (default 77), OCTCAL_SOAK_TIMEOUT,
# OCTCAL_SOAK_BUDGET_S (start no run after this many seconds: to split a soak into pieces).
# Prints one line per run and a summary: "soak: N runs, S stalls, W watchdog stops, K killed".
set -uo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${OCTCAL_BUILD_DIR:-$root/build}"
runs="${1:?usage: tools/soak.sh N [OUT_DIR]}"
out="${2:-$root/out/soak}"
timeout_s="${OCTCAL_SOAK_TIMEOUT:-180}"
export OCTCAL_DOMAIN="${OCTCAL_SOAK_DOMAIN:-77}"
export FASTRTPS_DEFAULT_PROFILES_FILE="$root/deploy/fastdds_profiles.xml"
bin="$build/services"
octcal="$build/tools/octcal/octcal"
mkdir -p "$out"
stalls=0 watchdogs=0 killed=0 shm_left=0
shm_count() { ls /dev/shm 2>/dev/null | grep -c '^fast' || true; }
budget_s="${OCTCAL_SOAK_BUDGET_S:-0}"
soak_start=$(date +%s)
done_runs=0
for run in $(seq "$runs"); do
  if [ "$budget_s" -gt 0 ] && [ $(( $(date +%s) - soak_start )) -ge "$budget_s" ]; then break; fi
  done_runs=$run
  dir="$out/run_$run"
  rm -rf "$dir"
  mkdir -p "$dir"
  shm_before="$(shm_count)"
  pids=()
  names=()
  start() {
    local name="$1"; shift
    "$bin/$name" "$@" >"$dir/$name.log" 2>&1 &
    pids+=("$!")
    names+=("$name")
  }
  start octcal-estimation --state "$dir/estimation_state.json"
  start octcal-distortion --calibrate-slides 3
  start octcal-tip-detection --model-wait 3600
  start octcal-acquisition --size tiny --render-threads 1
  start octcal-robot --size tiny --slides 3
  began=$(date +%s.%N)
  if "$octcal" calibrate --live --trajectory 1 --timeout "$timeout_s" --json >"$dir/calibration.json" 2>"$dir/calibrate.err"; then
    outcome=ok
  else
    outcome=STALL
    stalls=$((stalls + 1))
  fi
  took=$(awk -v a="$began" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
  for pid in "${pids[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  stop_note=""
  for n in "${!pids[@]}"; do
    pid="${pids[$n]}"
    for _ in $(seq 120); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    if kill -0 "$pid" 2>/dev/null; then
      killed=$((killed + 1)); stop_note+=" ${names[$n]}:KILLED"
      kill -KILL "$pid" 2>/dev/null
    fi
    wait "$pid" 2>/dev/null
    code=$?
    if [ "$code" = 3 ]; then watchdogs=$((watchdogs + 1)); stop_note+=" ${names[$n]}:watchdog"; fi
  done
  shm_after="$(shm_count)"
  [ "$shm_after" -gt "$shm_before" ] && shm_left=$((shm_left + shm_after - shm_before))
  echo "run $run: $outcome in ${took} s;${stop_note:- all stopped on SIGINT}; /dev/shm fast* files $shm_before -> $shm_after"
  if [ "$outcome" = STALL ]; then tail -2 "$dir/calibrate.err" | sed 's/^/    /'; fi
done
echo "soak: $done_runs runs, $stalls stalls, $watchdogs watchdog stops, $killed killed, $shm_left /dev/shm files left"
[ "$stalls" = 0 ] && [ "$killed" = 0 ]
