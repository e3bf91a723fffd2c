#!/usr/bin/env bash
# Builds the flashable Arduino Due image of the sensor-array firmware without the Arduino IDE:
# BUILD_DIR/magloc_due.elf and BUILD_DIR/magloc_due.bin (firmware/due/CMakeLists.txt has the
# recipe). Usage:
#   tools/build-due-firmware.sh [BUILD_DIR] [-DARDUINO_SAM_CORE=DIR ...]
# BUILD_DIR defaults to build-due. The Arduino SAM core is found in ../shared/arduino-sam (or
# any parent's shared/arduino-sam) or the newest ~/.arduino15/packages/arduino/hardware/sam/*;
# point ARDUINO_SAM_CORE at another one. Flash: firmware/README.md ("Flash with bossac").
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="build-due"
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then
  build="$1"
  shift
fi
cmake -S "$root/firmware/due" -B "$build" -G Ninja \
  --toolchain "$root/firmware/due/arm-none-eabi.cmake" "$@"
cmake --build "$build" -j2
echo "build-due-firmware: $build/magloc_due.bin"
