#!/usr/bin/env bash
# Volume transport across two network namespaces (issue #4, benchmark 3): two namespaces joined
# by a veth pair stand for the OCT workstation and the detection workstation. Measures, with
# the same program (octcal_net_bench), the raw TCP throughput of the link and the DDS volume
# throughput over UDPv4 through deploy/fastdds_profiles.xml's volume profile (its participant
# switched to UDP only with the peer as initial peer and data sharing off, since the two
# namespaces share /dev/shm and would otherwise talk through shared memory), and prints their
# ratio.
#
#   sudo tools/bench/netns-bench.sh [VOLUMES] [RATE]
#
# RATE (optional, e.g. 1gbit) shapes the link with tc's token bucket, as an OR's 1 GbE network.
# Needs root (ip netns, tc) and a build (tools/build.sh).
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
bench="$here/build/tools/bench/octcal_net_bench"
volumes="${1:-20}"
rate="${2:-}"
[[ -x "$bench" ]] || { echo "netns-bench: $bench not built (run tools/build.sh)" >&2; exit 1; }
[[ $EUID -eq 0 ]] || { echo "netns-bench: needs root for ip netns" >&2; exit 1; }

a=octcal_bench_a b=octcal_bench_b
work="$(mktemp -d)"
remove_namespaces() { ip netns del "$a" 2>/dev/null || true; ip netns del "$b" 2>/dev/null || true; }
trap 'remove_namespaces; rm -rf "$work"' EXIT
remove_namespaces
ip netns add "$a"
ip netns add "$b"
ip link add octcal_va netns "$a" type veth peer name octcal_vb netns "$b"
ip -n "$a" addr add 10.77.0.1/24 dev octcal_va
ip -n "$b" addr add 10.77.0.2/24 dev octcal_vb
for ns in "$a" "$b"; do ip -n "$ns" link set lo up; done
ip -n "$a" link set octcal_va up
ip -n "$b" link set octcal_vb up
if [[ -n "$rate" ]]; then
  ip netns exec "$a" tc qdisc add dev octcal_va root tbf rate "$rate" burst 1mbit latency 50ms
  ip netns exec "$b" tc qdisc add dev octcal_vb root tbf rate "$rate" burst 1mbit latency 50ms
fi
# Large socket buffers, as a deployment would allow them (the profile asks for 8 MiB); a
# container may refuse, and then the kernel's cap applies to TCP and DDS alike.
for ns in "$a" "$b"; do
  ip netns exec "$ns" sysctl -qw net.core.rmem_max=16777216 net.core.wmem_max=16777216 2>/dev/null ||
    echo "(socket buffers capped at $(ip netns exec "$ns" sysctl -n net.core.rmem_max) bytes in $ns)"
done

# The project's profiles with a UDP-only participant that knows its peer ($1), data sharing off.
profile() {
  awk -v peer="$1" '
      { sub(/<data_sharing><kind>AUTOMATIC<\/kind><\/data_sharing>/, "<data_sharing><kind>OFF</kind></data_sharing>") }
      /<participant profile_name="octcal_participant"/ { in_p = 1 }
      in_p && /<transport_id>octcal_shm<\/transport_id>/ { next }
      in_p && /<rtps>/ { print; print "        <builtin><initialPeersList><locator><udpv4><address>" peer "</address></udpv4></locator></initialPeersList></builtin>"; next }
      in_p && /<\/participant>/ { in_p = 0 }
      { print }' "$here/deploy/fastdds_profiles.xml"
}
profile 10.77.0.2 > "$work/a.xml"
profile 10.77.0.1 > "$work/b.xml"

echo "== raw TCP, $volumes × 64 MiB, namespace $a → $b${rate:+, shaped to $rate}"
ip netns exec "$b" "$bench" tcp-receive --volumes "$volumes" > "$work/tcp.json" &
receiver=$!
ip netns exec "$a" "$bench" tcp-send --peer 10.77.0.2 --volumes "$volumes"
wait "$receiver"
cat "$work/tcp.json"

echo "== DDS over UDPv4 (volume profile), $volumes × 64 MiB"
ip netns exec "$b" "$bench" dds-receive --profile "$work/b.xml" --volumes "$volumes" > "$work/dds.json" &
receiver=$!
ip netns exec "$a" "$bench" dds-send --profile "$work/a.xml" --volumes "$volumes" --timeout 30
wait "$receiver"
cat "$work/dds.json"

/usr/bin/python3 - "$work/tcp.json" "$work/dds.json" <<'EOF'
import json, sys
tcp, dds = (json.load(open(f)) for f in sys.argv[1:3])
print("DDS ÷ raw TCP throughput = %.2f  (≥ 0.8); DDS %.0f MiB/s (%.1f volumes/s, %d lost), TCP %.0f MiB/s"
      % (dds["MiB_per_s"] / tcp["MiB_per_s"], dds["MiB_per_s"], dds["volumes_per_s"], dds["lost"], tcp["MiB_per_s"]))
EOF
