#!/usr/bin/env bash
# Installs what is missing (tools/install-deps.sh), then configures and builds octcal (Release)
# into ${OCTCAL_BUILD_DIR:-build}. Used by both README commands and by CI.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${OCTCAL_BUILD_DIR:-$root/build}"
"$root/tools/install-deps.sh"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j"$(nproc)"
