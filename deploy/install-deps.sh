#!/usr/bin/env bash
# Installs the Debian 12 packages lumenfarm builds and tests with (nothing else).
# Skips apt entirely when everything is already there. With --missing it only prints the
# packages that are not installed.
set -euo pipefail
PACKAGES=(
  cmake ninja-build g++ pkg-config git
  libembree-dev libtbb-dev libopenexr-dev libpng-dev libjpeg62-turbo-dev
  libzmq3-dev cppzmq-dev libprotobuf-dev protobuf-compiler libhwloc-dev
  libspdlog-dev libfmt-dev nlohmann-json3-dev catch2
  python3 python3-numpy clang-format
  libcpp-httplib-dev
  chromium
  prometheus
  python3-matplotlib
  slurm-wlm
  munge
  python3-venv
  libssl-dev
)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${1:-}" = "--missing" ]; then  # print what is missing, install nothing
  echo "${missing[*]}"
  exit 0
fi
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "install-deps: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
