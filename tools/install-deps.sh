#!/usr/bin/env bash
# Installs every Debian 12 package magloc builds, tests or runs with. Idempotent: packages that
# are already present are left alone. Run as root (or with sudo available).
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git ccache
  clang-14 libclang-rt-14-dev clang-format-14 clang-tidy-14
  libeigen3-dev libceres-dev libgoogle-glog-dev libgflags-dev
  libglfw3-dev libglm-dev libgl-dev libgl1-mesa-dev libegl-dev
  libusb-1.0-0-dev
  liblcm-dev liblcm-bin libglib2.0-dev
  libimgui-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  libyaml-cpp-dev libcli11-dev libspdlog-dev libfmt-dev nlohmann-json3-dev libstb-dev
  xvfb xauth libgl1-mesa-dri mesa-utils
  gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib bossa-cli
  python3 python3-matplotlib
  python3-dev python3-venv python3-pip python3-numpy python3-scipy python3-pytest pybind11-dev
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages already installed"
  exit 0
fi

echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
