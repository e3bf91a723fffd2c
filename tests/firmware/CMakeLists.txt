# Firmware core tests: the host build against simulated chips, and the Cortex-M3 cross-compile.
magloc_test(firmware_core_test SOURCES firmware_core_test.cpp
  DEPS magloc_firmware_core magloc_hw TIMEOUT 60 LABELS quick)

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
