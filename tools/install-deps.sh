#!/usr/bin/env bash
# Installs, from Debian 12's packages, exactly what octcal needs to build, test and run.
# Idempotent: only missing packages are installed. Needs root (or sudo) and apt-get.
set -euo pipefail

packages=(
  build-essential cmake pkg-config git
  libeigen3-dev
  libopencv-dev
  libpcl-dev
  libfastrtps-dev libfastcdr-dev fastddsgen
  libprotobuf-dev protobuf-compiler
  libgtest-dev libgmock-dev libbenchmark-dev
  libcli11-dev nlohmann-json3-dev libspdlog-dev libfmt-dev
  libteem-dev zlib1g-dev libzstd-dev
  libceres-dev
  libboost-dev
  clang libclang-rt-14-dev  # the fuzzers (fuzz/): clang and its libFuzzer runtime
  libopenigtlink-dev
  python3-matplotlib
  # DDS Security credentials (deploy/security) and their tests: openssl; tcpdump (the packet
  # capture), faketime (the expired certificate's attack), iproute2 (the OR topology's network
  # namespaces), python3-yaml (compose_test).
  openssl tcpdump faketime iproute2 python3-yaml
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing ${#missing[@]} missing package(s): ${missing[*]}" >&2
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  sudo_cmd=(sudo)
fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
