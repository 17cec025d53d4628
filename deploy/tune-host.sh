#!/usr/bin/env bash
# Host tuning for octcal's services (as root):
# - /dev/shm, where Fast DDS keeps the acquisition's pool of volumes, on transparent huge pages.
#   The tip detection then gives back each volume's pages of the pool once it has read them
#   (--release-volume-pages auto; see services/dds/shared_pages.h) for ~1 ms a volume,
#   holding one volume's pages instead of the pool's four; on 4 KiB pages it does so only where
#   it measures mapping them again to be cheap (~45 ms a volume on the project's VM: it keeps them).
# - socket buffer caps of 16 MiB, so that the 8 MiB buffers deploy/fastdds_profiles.xml asks
#   for volumes across hosts are granted (the kernel silently caps them otherwise).
# Across hosts, give the link between the acquisition and the detection jumbo frames too
# (`ip link set DEV mtu 9000`, with switches that carry them): Fast DDS sends 64 kB datagrams,
# which a 1500-byte MTU cuts into ~45 IP fragments (tools/bench/netns-bench.sh measures both).
#
# Usage: deploy/tune-host.sh [--check]
#   (no option)  apply both now; prints the /etc/fstab and /etc/sysctl.d lines that keep them
#   --check      only say whether this host has them; exit status 1 when it has not
set -euo pipefail
mode="${1:-apply}"
case "$mode" in
  apply | --check) ;;
  *) echo "tune-host.sh: unknown option '$mode' (expected --check or nothing)" >&2; exit 2 ;;
esac
buffer_cap=16777216
shm_huge() { findmnt -n -o OPTIONS -M /dev/shm | tail -1 | tr ',' '\n' | sed -n 's/^huge=//p'; }
tuned() {
  local huge
  huge="$(shm_huge)"
  [[ "${huge:-never}" == within_size || "${huge:-never}" == always ]] &&
    (( $(sysctl -n net.core.rmem_max) >= buffer_cap && $(sysctl -n net.core.wmem_max) >= buffer_cap ))
}
if [[ "$mode" == --check ]]; then
  echo "/dev/shm huge pages: $(shm_huge | grep . || echo never); socket buffer caps:" \
       "rmem_max $(sysctl -n net.core.rmem_max), wmem_max $(sysctl -n net.core.wmem_max) (want ≥ $buffer_cap)"
  tuned
  exit
fi
if [[ ! -e /sys/kernel/mm/transparent_hugepage/shmem_enabled ]]; then
  echo "tune-host.sh: this kernel has no transparent huge pages for shared memory" >&2
  exit 1
fi
if [[ "$(id -u)" != 0 ]]; then
  echo "tune-host.sh: remounting /dev/shm and raising socket buffer caps need root (run it with sudo)" >&2
  exit 1
fi
mount -o remount,huge=within_size /dev/shm
for key in net.core.rmem_max net.core.wmem_max; do
  (( $(sysctl -n "$key") >= buffer_cap )) || sysctl -qw "$key=$buffer_cap"
done
echo "/dev/shm now: $(findmnt -n -o OPTIONS -M /dev/shm | tail -1)"
echo "socket buffer caps now: rmem_max $(sysctl -n net.core.rmem_max), wmem_max $(sysctl -n net.core.wmem_max)"
echo "to keep them across reboots, add to /etc/fstab:"
echo "  tmpfs /dev/shm tmpfs defaults,huge=within_size 0 0"
echo "and to /etc/sysctl.d/90-octcal.conf:"
echo "  net.core.rmem_max = $buffer_cap"
echo "  net.core.wmem_max = $buffer_cap"
