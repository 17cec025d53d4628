#!/usr/bin/env bash
# Volume transport across two network namespaces (docs/performance.md): two namespaces joined
# by a veth pair stand for the OCT workstation and the detection workstation. Measures, with
# the same program (octcal_net_bench), the raw TCP throughput of the link and the DDS volume
# throughput through deploy/fastdds_profiles.xml's volume profile (its participant switched to
# one network transport with the peer as initial peer and data sharing off, since the two
# namespaces share /dev/shm and would otherwise talk through shared memory), and prints their
# ratio.
#
#   sudo tools/bench/netns-bench.sh [VOLUMES] [RATE] [TRANSPORT]
#
# RATE (optional, e.g. 1gbit; "-" for none) shapes the link with tc's token bucket, as an OR's
# 1 GbE network. TRANSPORT is udp (default: Fast DDS's UDPv4, as the profiles deploy it) or tcp
# (Fast DDS's TCPv4: the receiver listens on port 5100, the sender connects to it; no CRC,
# since TCP checks its segments itself). OCTCAL_MTU sets the link's MTU (default the veth's
# 1500; 9000 for jumbo frames). OCTCAL_SECURITY=on (default) runs DDS with DDS Security and
# multi-host credentials (volumes encrypted, docs/security.md), off without. Needs root (ip
# netns, tc) and a build (tools/build.sh).
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
bench="$here/build/tools/bench/octcal_net_bench"
volumes="${1:-20}"
rate="${2:-}"
[[ "$rate" == "-" ]] && rate=""
transport="${3:-udp}"
mtu="${OCTCAL_MTU:-}"
[[ -z "$mtu" || "$mtu" =~ ^[0-9]+$ ]] || { echo "netns-bench: OCTCAL_MTU must be a number of bytes, not '$mtu'" >&2; exit 1; }
[[ "$transport" == udp || "$transport" == tcp ]] || { echo "netns-bench: TRANSPORT must be udp or tcp, not '$transport'" >&2; exit 1; }
[[ -x "$bench" ]] || { echo "netns-bench: $bench not built (run tools/build.sh)" >&2; exit 1; }
[[ $EUID -eq 0 ]] || { echo "netns-bench: needs root for ip netns" >&2; exit 1; }

a=octcal_bench_a b=octcal_bench_b
work="$(mktemp -d)"
remove_namespaces() { ip netns del "$a" 2>/dev/null || true; ip netns del "$b" 2>/dev/null || true; }
caps=""  # the host's socket buffer caps before the run: "rmem_max wmem_max"
restore_caps() { if [[ -n "$caps" ]]; then read -r r w <<< "$caps"; sysctl -qw net.core.rmem_max="$r" net.core.wmem_max="$w"; fi; }
trap 'remove_namespaces; rm -rf "$work"; restore_caps' EXIT
remove_namespaces
ip netns add "$a"
ip netns add "$b"
ip link add octcal_va netns "$a" type veth peer name octcal_vb netns "$b"
ip -n "$a" addr add 10.77.0.1/24 dev octcal_va
ip -n "$b" addr add 10.77.0.2/24 dev octcal_vb
for ns in "$a" "$b"; do ip -n "$ns" link set lo up; done
if [[ -n "$mtu" ]]; then
  ip -n "$a" link set octcal_va mtu "$mtu"
  ip -n "$b" link set octcal_vb mtu "$mtu"
fi
ip -n "$a" link set octcal_va up
ip -n "$b" link set octcal_vb up
if [[ -n "$rate" ]]; then
  ip netns exec "$a" tc qdisc add dev octcal_va root tbf rate "$rate" burst 1mbit latency 50ms
  ip netns exec "$b" tc qdisc add dev octcal_vb root tbf rate "$rate" burst 1mbit latency 50ms
fi
# Large socket buffers, as a deployment would allow them (the profile asks for 8 MiB). The caps
# are the host's (a namespace cannot raise them): raised for the run, restored after it.
caps="$(sysctl -n net.core.rmem_max) $(sysctl -n net.core.wmem_max)"
sysctl -qw net.core.rmem_max=16777216 net.core.wmem_max=16777216
[[ "$(sysctl -n net.core.rmem_max)" == 16777216 ]] ||
  echo "(socket buffers capped at $(sysctl -n net.core.rmem_max) bytes: the kernel refused 16 MiB)"

# The project's profiles with a participant on one network transport ($transport) that knows
# its peer, data sharing off. $1: the peer's address, or "listen" for the TCP receiver (its
# participant is the server the sender connects to).
tcp_port=5100
profile() {
  awk -v peer="$1" -v transport="$transport" -v port="$tcp_port" '
      { sub(/<data_sharing><kind>AUTOMATIC<\/kind><\/data_sharing>/, "<data_sharing><kind>OFF</kind></data_sharing>") }
      transport == "tcp" && /<\/transport_descriptors>/ {
        print "      <transport_descriptor>"
        print "        <transport_id>octcal_tcp</transport_id>"
        print "        <type>TCPv4</type>"
        print "        <sendBufferSize>8388608</sendBufferSize>"
        print "        <receiveBufferSize>8388608</receiveBufferSize>"
        print "        <calculate_crc>false</calculate_crc>"
        print "        <check_crc>false</check_crc>"
        print "        <enable_tcp_nodelay>true</enable_tcp_nodelay>"
        if (peer == "listen") print "        <listening_ports><port>" port "</port></listening_ports>"
        print "      </transport_descriptor>"
      }
      /<participant profile_name="octcal_participant"/ { in_p = 1 }
      in_p && transport == "tcp" && /<transport_id>octcal_udp<\/transport_id>/ { print "          <transport_id>octcal_tcp</transport_id>"; next }
      in_p && /<builtin>/ {
        print
        if (transport == "udp") print "          <initialPeersList><locator><udpv4><address>" peer "</address></udpv4></locator></initialPeersList>"
        else if (peer != "listen") print "          <initialPeersList><locator><tcpv4><address>" peer "</address><physical_port>" port "</physical_port></tcpv4></locator></initialPeersList>"
        next
      }
      in_p && /<\/participant>/ { in_p = 0 }
      { print }' "$here/deploy/fastdds_profiles.xml"
}
security=()
case "${OCTCAL_SECURITY:-on}" in
  on) "$here/deploy/security/make-credentials.sh" init "$work/credentials" --deployment multi-host >/dev/null
      security=(--security-dir "$work/credentials") ;;
  off) security=(--no-security) ;;
  *) echo "netns-bench: OCTCAL_SECURITY must be on or off" >&2; exit 1 ;;
esac
profile 10.77.0.2 > "$work/a.xml"
if [[ "$transport" == tcp ]]; then profile listen > "$work/b.xml"; else profile 10.77.0.1 > "$work/b.xml"; fi

echo "== raw TCP, $volumes × 64 MiB, namespace $a → $b${rate:+, shaped to $rate}"
ip netns exec "$b" "$bench" tcp-receive --volumes "$volumes" > "$work/tcp.json" &
receiver=$!
ip netns exec "$a" "$bench" tcp-send --peer 10.77.0.2 --volumes "$volumes"
wait "$receiver"
cat "$work/tcp.json"

echo "== DDS over ${transport^^}v4 (volume profile), $volumes × 64 MiB, DDS Security ${OCTCAL_SECURITY:-on}"
ip netns exec "$b" "$bench" dds-receive --profile "$work/b.xml" --volumes "$volumes" "${security[@]}" > "$work/dds.json" &
receiver=$!
# Fast DDS 2.9's TCP client does not come back to a server that was not listening yet.
if [[ "$transport" == tcp ]]; then
  for _ in $(seq 200); do ip netns exec "$b" ss -ltn | grep -q ":$tcp_port " && break; sleep 0.05; done
fi
ip netns exec "$b" nstat -n  # counters from here on
ip netns exec "$a" "$bench" dds-send --profile "$work/a.xml" --volumes "$volumes" --timeout 30 "${security[@]}"
wait "$receiver"
cat "$work/dds.json"
# Datagrams the receiver's kernel dropped (full socket buffer, fragments not reassembled): each
# costs Fast DDS a repair round.
echo "receiver's drops: $(ip netns exec "$b" nstat -az UdpRcvbufErrors UdpInErrors IpReasmFails IpReasmTimeout |
                           awk '!/^#/ { printf "%s %s  ", $1, $2 }')"

/usr/bin/python3 - "$work/tcp.json" "$work/dds.json" <<'EOF'
import json, sys
tcp, dds = (json.load(open(f)) for f in sys.argv[1:3])
print("DDS ÷ raw TCP throughput = %.2f  (≥ 0.8); DDS %.0f MiB/s (%.1f volumes/s, %d lost), TCP %.0f MiB/s"
      % (dds["MiB_per_s"] / tcp["MiB_per_s"], dds["MiB_per_s"], dds["volumes_per_s"], dds["lost"], tcp["MiB_per_s"]))
EOF
