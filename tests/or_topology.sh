#!/usr/bin/env bash
# The operating room's topology (docs/security.md): four network namespaces joined by
# a Linux bridge stand for its machines, each with its own /dev/shm (a tmpfs bound over it in
# the host's processes) and only its own identities:
#   robot-host         10.73.0.11  octcal-robot
#   oct-host           10.73.0.12  octcal-acquisition, octcal-distortion (calibration mode)
#   segmentation-host  10.73.0.13  octcal-tip-detection, octcal-estimation
#   navigation-host    10.73.0.14  octcal-bridge, a plain navigation subscriber (octcal echo),
#                                  the operator's `octcal calibrate --live`
# The whole pipeline (simulated world, 3 slides then trajectory #1) runs across them over UDP
# with DDS Security on (multi-host credentials) and deploy/or/fastdds_profiles.xml's discovery:
# unicast to fixed initial peers, multicast switched off on every interface so nothing can
# rely on it. docker/compose.yaml deploys the same hosts (tests/compose_test checks the two
# agree: the HOSTS table below is what it reads).
#
#   sudo tests/or_topology.sh [--size tiny|small|full] [--rate RATE] [--security on|off]
#                             [--reference] [--capture] [--out DIR] [--domain D]
#                             [--link-down HOST] [--down-seconds S] [--late-navigation]
#
# --rate shapes every host's link with tc's token bucket (1gbit, 10gbit), as
# tools/bench/netns-bench.sh does. --reference also runs the same services on one host (no
# namespaces, the one-host credentials) and fails unless both calibrations agree to 1e-9.
# --capture records the bridge's traffic (tcpdump) and fails if the calibration's translation
# is in it as plaintext. --link-down pulls HOST's cable (its veth down) for --down-seconds
# (default 5) once the estimator has used its 10th tip, and fails unless the run then completes
# (with --reference: to the same calibration). --late-navigation starts the navigation host's
# bridge and subscriber only after the calibration is complete: they must get it within 15 s
# (the result is durable). Prints the calibration, the navigation subscriber's and the bridge's
# view of it and the per-volume timings (as deploy/run-pipeline.sh); exits non-zero on any
# failure, and removes its namespaces, bridge and mounts whatever happens.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${OCTCAL_BUILD_DIR:-$root/build}"
size=small rate="" security=on reference=0 capture=0 out="" domain=80
link_down="" down_seconds=5 late_navigation=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --size) size="$2"; shift 2 ;;
    --rate) rate="$2"; shift 2 ;;
    --security) security="$2"; shift 2 ;;
    --reference) reference=1; shift ;;
    --capture) capture=1; shift ;;
    --out) out="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --link-down) link_down="$2"; shift 2 ;;
    --down-seconds) down_seconds="$2"; shift 2 ;;
    --late-navigation) late_navigation=1; shift ;;
    *) echo "or_topology: unknown option $1" >&2; exit 2 ;;
  esac
done
[[ "$size" =~ ^(tiny|small|full)$ ]] || { echo "or_topology: --size is tiny, small or full" >&2; exit 2; }
[[ "$security" == on || "$security" == off ]] || { echo "or_topology: --security is on or off" >&2; exit 2; }
[[ "$down_seconds" =~ ^[0-9]+$ ]] || { echo "or_topology: --down-seconds is a whole number of seconds" >&2; exit 2; }
[[ $EUID -eq 0 ]] || { echo "or_topology: needs root (ip netns, mount, tc)" >&2; exit 1; }
bin="$build/services" octcal="$build/tools/octcal/octcal"
for b in "$bin/octcal-robot" "$octcal"; do [[ -x "$b" ]] || { echo "or_topology: $b not built" >&2; exit 1; }; done
if [[ $capture == 1 ]]; then command -v tcpdump >/dev/null || { echo "or_topology: tcpdump missing (tools/install-deps.sh)" >&2; exit 1; }; fi

# HOST ADDRESS IDENTITIES: the hosts, their addresses and the identities each holds.
HOSTS="robot-host 10.73.0.11 robot
oct-host 10.73.0.12 acquisition,distortion
segmentation-host 10.73.0.13 tip-detection,estimation
navigation-host 10.73.0.14 bridge,navigation,operator"
if [[ -n "$link_down" ]] && ! grep -q "^$link_down " <<< "$HOSTS"; then
  echo "or_topology: --link-down $link_down: not one of the hosts ($(cut -d' ' -f1 <<< "$HOSTS" | tr '\n' ' '))" >&2
  exit 2
fi
profile="$root/deploy/or/fastdds_profiles.xml"
bridge=octcal_orbr
work="$(mktemp -d /tmp/octcal_or.XXXXXX)"
out="${out:-$work/out}"
mkdir -p "$out/logs"
ns() { echo "octcal_or_${1%-host}"; }

pids=()
names=()
caps=""
cleanup() {
  local code=$?
  for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$p" 2>/dev/null || true
    wait "$p" 2>/dev/null || true
  done
  while read -r host _; do
    ip netns del "$(ns "$host")" 2>/dev/null || true
    umount "$work/shm/$host" 2>/dev/null || true
  done <<< "$HOSTS"
  ip link del "$bridge" 2>/dev/null || true
  if [[ -n "$caps" ]]; then read -r r w <<< "$caps"; sysctl -qw net.core.rmem_max="$r" net.core.wmem_max="$w"; fi
  [[ -n "${OCTCAL_OR_KEEP:-}" ]] || rm -rf "$work"
  exit "$code"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# Leftovers of a run that was killed before its cleanup.
while read -r host _; do ip netns del "$(ns "$host")" 2>/dev/null || true; done <<< "$HOSTS"
ip link del "$bridge" 2>/dev/null || true

# The network: a bridge, and per host a namespace on a veth into it.
ip link add "$bridge" type bridge
ip link set "$bridge" up
while read -r host address _; do
  n="$(ns "$host")"
  ip netns add "$n"
  ip link add "or_${host%%-*}" type veth peer name eth0 netns "$n"
  ip link set "or_${host%%-*}" master "$bridge" up
  ip -n "$n" addr add "$address/24" dev eth0
  ip -n "$n" link set lo up
  # No multicast anywhere: discovery must work by unicast alone.
  ip -n "$n" link set eth0 multicast off
  ip -n "$n" link set eth0 up
  if [[ -n "$rate" ]]; then ip netns exec "$n" tc qdisc add dev eth0 root tbf rate "$rate" burst 1mbit latency 50ms; fi
  mkdir -p "$work/shm/$host"
  mount -t tmpfs -o size=2g "octcal_or_$host" "$work/shm/$host"
done <<< "$HOSTS"
# The socket buffers the profile asks for (8 MiB); the caps are the host's (netns-bench.sh).
caps="$(sysctl -n net.core.rmem_max) $(sysctl -n net.core.wmem_max)"
sysctl -qw net.core.rmem_max=16777216 net.core.wmem_max=16777216

# Credentials: made once (multi-host: volumes encrypted too), then each host gets the shared
# files and its own identities only, as a real host would.
security_args=()
if [[ $security == on ]]; then
  "$root/deploy/security/make-credentials.sh" init "$work/credentials" --deployment multi-host >/dev/null
  while read -r host _ identities; do
    mkdir -p "$work/hosts/$host"
    cp "$work/credentials"/{identity_ca.pem,permissions_ca.pem,governance.smime,deployment} "$work/hosts/$host/"
    for id in ${identities//,/ }; do cp -r "$work/credentials/$id" "$work/hosts/$host/"; done
  done <<< "$HOSTS"
fi

# on HOST NAME CMD...: a process of HOST in the background (its network, its /dev/shm, its
# credentials), logging into $out/logs/NAME.log.
on() {
  local host="$1" name="$2"; shift 2
  local sec=(--no-security)
  [[ $security == on ]] && sec=(--security-dir "$work/hosts/$host")
  ip netns exec "$(ns "$host")" sh -c 'mount --bind "$0" /dev/shm && exec "$@"' "$work/shm/$host" \
    "$@" --domain "$domain" --profile "$profile" "${sec[@]}" >"$out/logs/$name.log" 2>&1 &
  pids+=("$!")
  names+=("$name")
}
# run HOST NAME CMD...: the same in the foreground; its stdout to $out/NAME.json.
run() {
  local host="$1" name="$2"; shift 2
  local sec=(--no-security)
  [[ $security == on ]] && sec=(--security-dir "$work/hosts/$host")
  ip netns exec "$(ns "$host")" sh -c 'mount --bind "$0" /dev/shm && exec "$@"' "$work/shm/$host" \
    "$@" --domain "$domain" --profile "$profile" "${sec[@]}" >"$out/$name.json" 2>"$out/logs/$name.log"
}

if [[ $capture == 1 ]]; then
  tcpdump -i "$bridge" -U -n -w "$out/bridge.pcap" udp 2>"$out/logs/tcpdump.log" &
  pids+=("$!"); names+=(tcpdump)
  for _ in $(seq 100); do grep -q "listening on" "$out/logs/tcpdump.log" && break; sleep 0.05; done
fi

echo "== OR topology: 4 hosts on $bridge${rate:+ shaped to $rate}, DDS Security $security, $size volumes, domain $domain"
on segmentation-host estimation "$bin/octcal-estimation"
on oct-host distortion "$bin/octcal-distortion" --calibrate-slides 3 --model-out "$out/distortion.json"
on segmentation-host tip-detection "$bin/octcal-tip-detection" --model-wait 3600
on oct-host acquisition "$bin/octcal-acquisition" --size "$size" --render-threads 2
on robot-host robot "$bin/octcal-robot" --size "$size" --slides 3 --truth-out "$out/truth.json"
start_navigation() {
  on navigation-host bridge "$bin/octcal-bridge" --bind 10.73.0.14
  on navigation-host subscriber "$octcal" echo octcal/calibration/result --security-role navigation --timeout 900
}
[[ $late_navigation == 1 ]] || start_navigation
# Discovery by unicast only: no participant listens on the domain's multicast discovery port.
sleep 2
multicast_port=$((7400 + 250 * domain))
while read -r host _; do
  if ip netns exec "$(ns "$host")" ss -uan | grep -q ":$multicast_port "; then
    echo "or_topology: a participant on $host listens for multicast discovery (port $multicast_port)" >&2
    exit 1
  fi
done <<< "$HOSTS"
echo "  discovery: unicast to the hosts' fixed addresses; no participant listens on multicast port $multicast_port"
if [[ -n "$link_down" ]]; then
  # The cable of $link_down, pulled for $down_seconds s once the run is well under way.
  (
    until [[ "$(grep -c "tip used" "$out/logs/estimation.log" 2>/dev/null)" -ge 10 ]]; do sleep 0.1; done
    ip -n "$(ns "$link_down")" link set eth0 down
    echo "$(date +%s.%N) down after $(grep -c "tip used" "$out/logs/estimation.log") tips used"
    sleep "$down_seconds"
    ip -n "$(ns "$link_down")" link set eth0 up
    echo "$(date +%s.%N) up"
  ) >"$out/logs/link.log" 2>&1 &
  pids+=("$!"); names+=(link)
fi
started=$(date +%s.%N)
if ! run navigation-host operator "$octcal" calibrate --live --trajectory 1 --json --timeout 900; then
  echo "or_topology: no calibration across the hosts: $(cat "$out/operator.json")" >&2
  for n in "${names[@]}"; do echo "---- $n"; tail -5 "$out/logs/$n.log"; done >&2
  exit 1
fi
elapsed=$(awk -v a="$started" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
if [[ -n "$link_down" ]]; then
  # A run that ended before the cable was back proves nothing about resuming.
  grep -q " up$" "$out/logs/link.log" ||
    { echo "or_topology: the run ended before $link_down's link was down and up again: $(cat "$out/logs/link.log")" >&2; exit 1; }
  echo "  $link_down's link down for $down_seconds s ($(head -1 "$out/logs/link.log" | cut -d' ' -f2-)); the run resumed and completed"
fi
if [[ $late_navigation == 1 ]]; then
  late_start=$(date +%s.%N)
  start_navigation
  for _ in $(seq 150); do grep -q '"complete":true' "$out/logs/subscriber.log" 2>/dev/null && break; sleep 0.1; done
  echo "  navigation started after the calibration: the complete one came $(awk -v a="$late_start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }') s later"
fi
sleep 1  # the subscriber's copy of the durable result

python3 - "$out" "$elapsed" <<'EOF'
import json, sys
out, elapsed = sys.argv[1], sys.argv[2]
cal = json.load(open(out + "/operator.json"))
print("  calibration from %d pairs in %s s: T = %s mm, e_i mean %.2f um" %
      (cal["frames_used"], elapsed, ", ".join("%.6f" % t for t in cal["translation_mm"]), 1000 * cal["mean_residual_mm"]))
EOF
# The subscriber's stdout went to its log with its stderr: its JSON lines are the samples.
heard="$(grep -c '^{' "$out/logs/subscriber.log" || true)"
python3 - "$out" <<'EOF' || { echo "or_topology: the navigation subscriber did not receive the calibration" >&2; exit 1; }
import json, sys
out = sys.argv[1]
cal = json.load(open(out + "/operator.json"))
subs = [json.loads(l) for l in open(out + "/logs/subscriber.log") if l.startswith("{")]
complete = [s for s in subs if s.get("complete") and s["header"]["run_id"] == cal["run_id"]]
assert complete and complete[-1]["matrix"] == cal["matrix"], "subscriber's calibration differs"
print("  navigation subscriber: %d samples, the complete one equal to the operator's" % len(subs))
EOF
grep -h "listening on" "$out/logs/bridge.log" | sed 's/^.*\] /  bridge: /'
echo "  $heard calibration samples on the navigation host"
median() { sort -n | awk '{ v[NR] = $1 } END { if (NR) print v[int((NR + 1) / 2)]; else print "nan" }'; }
detection_s="$(grep -o "detection [0-9.]* s," "$out/logs/tip-detection.log" | awk '{ print $2 }' | median)"
used_s="$(grep -o "tip used [0-9.]* s after" "$out/logs/estimation.log" | awk '{ print $3 }' | median)"
echo "  $(grep -c "tip used" "$out/logs/estimation.log") volumes: detection ${detection_s} s, tip used ${used_s} s after its volume (median)"
if [[ $security == on ]]; then
  grep -L "DDS Security on" "$out"/logs/{estimation,distortion,tip-detection,acquisition,robot,bridge}.log | sed 's/^/  NOT SECURED: /' | grep . && exit 1
  echo "  every service secured (multi-host credentials, its host's identities only)"
fi

if [[ $capture == 1 ]]; then
  kill -INT "${pids[-1]}" 2>/dev/null; sleep 0.5
  python3 - "$out" "$security" <<'EOF' || exit 1
import json, struct, sys
out, security = sys.argv[1], sys.argv[2]
cal = json.load(open(out + "/operator.json"))
needle = struct.pack("<3d", *cal["translation_mm"])
data = open(out + "/bridge.pcap", "rb").read()
found = needle in data
print("  capture of the bridge: %d bytes, the calibration's translation %s" % (len(data), "IN PLAINTEXT" if found else "not in it"))
sys.exit(1 if found and security == "on" else 0)
EOF
fi

if [[ $reference == 1 ]]; then
  echo "== the same services on one host (loopback, one-host credentials)"
  ref="$work/reference"
  mkdir -p "$ref/logs"
  ref_sec=(--no-security)
  if [[ $security == on ]]; then
    "$root/deploy/security/make-credentials.sh" init "$work/one-host" --deployment one-host >/dev/null
    ref_sec=(--security-dir "$work/one-host")
  fi
  rpids=()
  start_ref() { local name="$1"; shift; "$@" --domain $((domain + 1)) "${ref_sec[@]}" >"$ref/logs/$name.log" 2>&1 & rpids+=("$!"); pids+=("$!"); }
  start_ref estimation "$bin/octcal-estimation"
  start_ref distortion "$bin/octcal-distortion" --calibrate-slides 3
  start_ref tip-detection "$bin/octcal-tip-detection" --model-wait 3600
  start_ref acquisition "$bin/octcal-acquisition" --size "$size" --render-threads 2
  start_ref robot "$bin/octcal-robot" --size "$size" --slides 3
  "$octcal" calibrate --live --trajectory 1 --json --timeout 900 --domain $((domain + 1)) "${ref_sec[@]}" >"$ref/calibration.json" ||
    { echo "or_topology: the one-host run failed: $(cat "$ref/calibration.json")" >&2; exit 1; }
  for p in "${rpids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  python3 - "$out/operator.json" "$ref/calibration.json" <<'EOF'
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:3])
flat = lambda m: [x for row in m for x in row]
d = max(abs(x - y) for x, y in zip(flat(a["matrix"]), flat(b["matrix"])))
print("  one host: %d pairs; largest difference of the two matrices %.3g" % (b["frames_used"], d))
# The same volumes, detections and solver on either side: equal to rounding.
sys.exit(0 if d < 1e-9 and a["frames_used"] == b["frames_used"] else 1)
EOF
fi
echo "or_topology: ok (logs in $out)"
