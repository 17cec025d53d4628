#!/usr/bin/env bash
# The distributed pipeline end to end (design.md §4), on loopback DDS with the simulated world:
# starts every service, calibrates the OCT's distortion from slide volumes, runs paper
# trajectory #1, prints the calibration and its error against the simulator's hidden truth,
# then stops every service with SIGINT and checks that nothing is left behind (processes,
# shared-memory files).
#
# Environment: OCTCAL_SIZE (full | small | tiny; default full), OCTCAL_RENDER_THREADS (the
# simulated OCT's, default 2), OCTCAL_DETECTION_THREADS (default 1), OCTCAL_PAGE_RELEASE (the
# tip detection's --release-volume-pages, default auto), OCTCAL_DOMAIN (default 42), OCTCAL_OUT
# (default out/pipeline), OCTCAL_BUILD_DIR, OCTCAL_SECURITY_DIR (DDS Security credentials,
# default the build tree's security/, made there if missing), OCTCAL_SECURITY=off (run without
# DDS Security: every service logs it; docs/security.md).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${OCTCAL_BUILD_DIR:-$root/build}"
out="${OCTCAL_OUT:-$root/out/pipeline}"
size="${OCTCAL_SIZE:-full}"
export OCTCAL_DOMAIN="${OCTCAL_DOMAIN:-42}"
export FASTRTPS_DEFAULT_PROFILES_FILE="$root/deploy/fastdds_profiles.xml"
"$root/tools/build.sh" >/dev/null
bin="$build/services"
octcal="$build/tools/octcal/octcal"
rm -rf "$out"
mkdir -p "$out/logs"
if [[ "${OCTCAL_SECURITY:-on}" == off ]]; then
  echo "== DDS Security OFF (OCTCAL_SECURITY=off): the services say so in their logs"
else
  export OCTCAL_SECURITY_DIR="${OCTCAL_SECURITY_DIR:-$build/security}"
  [[ -f "$OCTCAL_SECURITY_DIR/governance.smime" ]] ||
    "$root/deploy/security/make-credentials.sh" init "$OCTCAL_SECURITY_DIR" --deployment one-host
  echo "== DDS Security on: $(cat "$OCTCAL_SECURITY_DIR/deployment") credentials in $OCTCAL_SECURITY_DIR"
fi

shm_before="$(ls /dev/shm | grep -c '^fast' || true)"
pids=()
names=()
start() {  # NAME ARGS...: a service in the background, its log in $out/logs/NAME.log
  local name="$1"; shift
  "$bin/$name" "$@" >"$out/logs/$name.log" 2>&1 &
  pids+=("$!")
  names+=("$name")
}
peak_memory() {  # each service's peak resident set (VmHWM) and what it holds now, while it still runs
  local line="== peak RSS (now: private + shared memory):"
  for n in "${!pids[@]}"; do
    line+=" ${names[$n]} $(awk '/^VmHWM/ { peak = $2 } /^RssAnon/ { anon = $2 } /^RssShmem/ { shm = $2 }
                               END { printf "%.0f MiB (%.0f + %.0f)", peak / 1024, anon / 1024, shm / 1024 }' \
                               "/proc/${pids[$n]}/status" 2>/dev/null || echo "?"),"
  done
  echo "${line%,}"
}
stop_all() {
  local stray=0
  peak_memory
  for pid in "${pids[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    if kill -0 "$pid" 2>/dev/null; then stray=1; echo "process $pid did not stop; killing it"; kill -KILL "$pid"; fi
    wait "$pid" 2>/dev/null || true
  done
  local shm_after
  shm_after="$(ls /dev/shm | grep -c '^fast' || true)"
  echo "== stopped ${#pids[@]} services: $([ "$stray" = 0 ] && echo "all within 5 s" || echo "some had to be killed"), " \
       "shared-memory files $shm_before before, $shm_after after"
}
trap stop_all EXIT

echo "== services on DDS domain $OCTCAL_DOMAIN ($size volumes; logs in $out/logs)"
start octcal-estimation --state "$out/estimation_state.json"
start octcal-distortion --calibrate-slides 3 --model-out "$out/distortion.json"
start octcal-tip-detection --model-wait 3600 --threads "${OCTCAL_DETECTION_THREADS:-1}" \
  --release-volume-pages "${OCTCAL_PAGE_RELEASE:-auto}"
start octcal-acquisition --size "$size" --render-threads "${OCTCAL_RENDER_THREADS:-2}"
start octcal-robot --size "$size" --slides 3 --truth-out "$out/truth.json"
"$octcal" topics --wait 2

echo "== calibration run: 3 slide volumes for the fan model, then trajectory #1 (31 moves)"
"$octcal" calibrate --live --trajectory 1 --out "$out/calibration.json" --tfm "$out/calibration.tfm"
grep -h "distortion model" "$out/logs/octcal-distortion.log" | tail -1 | sed 's/^.*\] /  /'

echo "== against the simulator's hidden ground truth"
python3 "$root/tools/compare_truth.py" "$out/calibration.json" "$out/truth.json"
echo "== per volume, medians from the logs: the detection; the tip written, and used by the estimation, after its volume"
median() { sort -n | awk '{ v[NR] = $1 } END { if (NR) print v[int((NR + 1) / 2)]; else print "nan" }'; }
detection_s="$(grep -o "detection [0-9.]* s," "$out/logs/octcal-tip-detection.log" | awk '{ print $2 }' | median)"
tip_s="$(grep -o "tip [0-9.]* s after" "$out/logs/octcal-tip-detection.log" | awk '{ print $2 }' | median)"
used_s="$(grep -o "tip used [0-9.]* s after" "$out/logs/octcal-estimation.log" | awk '{ print $3 }' | median)"
echo "  $(grep -c "tip used" "$out/logs/octcal-estimation.log") volumes: detection ${detection_s} s; tip ${tip_s} s, used ${used_s} s" \
     "after its volume; ÷ the OCT's 1.21 s per volume = $(awk -v l="$used_s" 'BEGIN { printf "%.3f", l / 1.21 }')"
echo "results in $out"
