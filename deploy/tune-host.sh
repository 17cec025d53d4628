#!/usr/bin/env bash
# Host tuning for octcal on one host (as root): /dev/shm, where Fast DDS keeps the
# acquisition's pool of volumes, on transparent huge pages. The tip detection then gives back
# each volume's pages of the pool once it has read them (--release-volume-pages auto; see
# services/support/shared_pages.h) for ~1 ms a volume instead of ~45 ms on 4 KiB pages, holding
# one volume's pages instead of the pool's four, and 64 MiB volumes are written and read with
# 32 page faults instead of 16384.
#
# Usage: deploy/tune-host.sh [--check]
#   (no option)  remount /dev/shm with huge=within_size now; prints the /etc/fstab line that
#                keeps it across reboots
#   --check      only say whether /dev/shm has huge pages; exit status 1 when it has not
set -euo pipefail
mode="${1:-apply}"
case "$mode" in
  apply | --check) ;;
  *) echo "tune-host.sh: unknown option '$mode' (expected --check or nothing)" >&2; exit 2 ;;
esac
huge="$(findmnt -n -o OPTIONS -M /dev/shm | tail -1 | tr ',' '\n' | sed -n 's/^huge=//p')"
if [ "$mode" = --check ]; then
  echo "/dev/shm huge pages: ${huge:-never}"
  [ "${huge:-never}" = within_size ] || [ "${huge:-never}" = always ]
  exit
fi
if [ ! -e /sys/kernel/mm/transparent_hugepage/shmem_enabled ]; then
  echo "tune-host.sh: this kernel has no transparent huge pages for shared memory" >&2
  exit 1
fi
if [ "$(id -u)" != 0 ]; then
  echo "tune-host.sh: remounting /dev/shm needs root (run it with sudo)" >&2
  exit 1
fi
mount -o remount,huge=within_size /dev/shm
echo "/dev/shm now: $(findmnt -n -o OPTIONS -M /dev/shm | tail -1)"
echo "to keep it across reboots, add to /etc/fstab:"
echo "  tmpfs /dev/shm tmpfs defaults,huge=within_size 0 0"
