# Firmware core tests: the host build against simulated chips, and the Cortex-M3 cross-compile.
magloc_test(firmware_core_test SOURCES firmware_core_test.cpp
  DEPS magloc_firmware_core magloc_hw TIMEOUT 60)
# The timing budget (magloc_fw/timing_budget.h) against the core on simulated chips; prints
# the worst-case loop time.
magloc_test(firmware_timing_test SOURCES firmware_timing_test.cpp
  DEPS magloc_firmware_core magloc_hw TIMEOUT 60 LABELS firmware)

# The core must build for the Arduino Due (Cortex-M3, gnu++11 as in the Arduino SAM core).
find_program(MAGLOC_ARM_CXX arm-none-eabi-g++)
if(MAGLOC_ARM_CXX)
  add_test(NAME firmware_cross_compile_cortex_m3
    COMMAND ${CMAKE_COMMAND} -DCXX=${MAGLOC_ARM_CXX} -DSRC_DIR=${MAGLOC_FIRMWARE_CORE_DIR}
      -DOUT_DIR=${CMAKE_CURRENT_BINARY_DIR}/cortex_m3
      -DSKETCH=${MAGLOC_SOURCE_DIR}/firmware/due/magloc_due/magloc_due.ino
      -DSTUB_DIR=${CMAKE_CURRENT_SOURCE_DIR}/arduino_stub
      -P ${CMAKE_CURRENT_SOURCE_DIR}/cross_compile.cmake)
  set_tests_properties(firmware_cross_compile_cortex_m3 PROPERTIES TIMEOUT 120 LABELS firmware)
else()
  message(WARNING "arm-none-eabi-g++ not found: the firmware cross-compile test is not registered "
                  "(tools/install-deps.sh installs gcc-arm-none-eabi)")
endif()

# The flashable Due image (firmware/due) against the real Arduino SAM core: built by the test
# itself with the cross toolchain (ccache makes a rebuild a few seconds), then checked
# (due_image.cmake). Skipped, with the reason, when there is no core or no cross compiler.
include(${MAGLOC_SOURCE_DIR}/firmware/due/cmake/ArduinoSamCore.cmake)
magloc_find_arduino_sam_core(ARDUINO_SAM_CORE ${MAGLOC_SOURCE_DIR})
find_program(MAGLOC_ARM_CC arm-none-eabi-gcc)
set(due_core "${ARDUINO_SAM_CORE}")
if(NOT MAGLOC_ARM_CC)
  set(due_core "")
elseif(ARDUINO_SAM_CORE)
  magloc_check_arduino_sam_core(${ARDUINO_SAM_CORE} core_error)
  if(core_error)
    message(WARNING "ARDUINO_SAM_CORE: ${core_error}; firmware_due_image will fail")
  endif()
endif()
add_test(NAME firmware_due_image
  COMMAND ${CMAKE_COMMAND} -DCORE=${due_core} -DDUE_SRC=${MAGLOC_SOURCE_DIR}/firmware/due
    -DBUILD_DIR=${CMAKE_CURRENT_BINARY_DIR}/due
    -DTOOLCHAIN=${MAGLOC_SOURCE_DIR}/firmware/due/arm-none-eabi.cmake
    -DTOOLCHAIN_GCC=${MAGLOC_ARM_CC}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/due_image.cmake)
set_tests_properties(firmware_due_image PROPERTIES TIMEOUT 600 LABELS firmware
  SKIP_REGULAR_EXPRESSION "\\[SKIPPED\\]")
