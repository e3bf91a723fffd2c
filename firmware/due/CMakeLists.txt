# The flashable Arduino Due image of the magloc sensor-array firmware, without the Arduino IDE:
# the SAM core (cores/arduino), the variant arduino_due_x, libraries/SPI, the portable core
# (firmware/MaglocCore) and the sketch (magloc_due/magloc_due.ino), compiled and linked with
# the recipe of the core's platform.txt / boards.txt for board arduino_due_x
# ("Arduino Due (Native USB Port)", arduino:sam:arduino_due_x), as arduino-cli does it:
#
#   sketch .ino -> .ino.cpp (#include <Arduino.h> + the sketch), libraries compiled to objects,
#   core + variant compiled into core.a, linked by arm-none-eabi-gcc with the variant's
#   flash.ld, libsam_sam3x8e_gcc_rel.a, -lm -lgcc; then objcopy -O binary.
#
# Outputs: magloc_due.elf, magloc_due.bin (what bossac flashes), magloc_due.map.
# Build:   tools/build-due-firmware.sh [BUILD_DIR]   (or: cmake -S firmware/due -B build-due
#          --toolchain firmware/due/arm-none-eabi.cmake [-DARDUINO_SAM_CORE=DIR] && cmake
#          --build build-due)
cmake_minimum_required(VERSION 3.25)
if(NOT CMAKE_TOOLCHAIN_FILE)
  set(CMAKE_TOOLCHAIN_FILE ${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi.cmake)
endif()
project(magloc_due LANGUAGES C CXX ASM)

include(${CMAKE_CURRENT_LIST_DIR}/cmake/ArduinoSamCore.cmake)
magloc_find_arduino_sam_core(ARDUINO_SAM_CORE ${CMAKE_CURRENT_LIST_DIR})
if(NOT ARDUINO_SAM_CORE)
  message(FATAL_ERROR "no Arduino SAM core found: pass -DARDUINO_SAM_CORE=DIR (a Boards-Manager "
    "install, ~/.arduino15/packages/arduino/hardware/sam/<version>, or ../shared/arduino-sam)")
endif()
magloc_check_arduino_sam_core(${ARDUINO_SAM_CORE} core_error)
if(core_error)
  message(FATAL_ERROR "ARDUINO_SAM_CORE: ${core_error}")
endif()
message(STATUS "Arduino SAM core: ${ARDUINO_SAM_CORE}")

get_filename_component(CORE ${ARDUINO_SAM_CORE} REALPATH)
set(VARIANT ${CORE}/variants/arduino_due_x)
set(SYSTEM ${CORE}/system)
get_filename_component(MAGLOC_FIRMWARE_DIR ${CMAKE_CURRENT_LIST_DIR}/.. ABSOLUTE)

# ccache: base_dir = the source tree (as in the main build), so every checkout shares the cache:
# its own sources compile with relative paths, the core with its real absolute path. The
# build directory is not hashed (it only reaches the debug info, never the .bin).
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  get_filename_component(base ${MAGLOC_FIRMWARE_DIR}/.. REALPATH)
  foreach(lang C CXX ASM)
    set(CMAKE_${lang}_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${base}
      CCACHE_NOHASHDIR=1 ${CCACHE_PROGRAM})
  endforeach()
endif()

# --- platform.txt / boards.txt, board arduino_due_x -------------------------------------------
# runtime.ide.version: arduino-cli reports 10607.
set(ARDUINO_IDE_VERSION 10607 CACHE STRING "ARDUINO= define (runtime.ide.version)")
set(mcu_flags -mcpu=cortex-m3 -mthumb)
# compiler.warning_flags: arduino-cli's default "none" is -w.
set(c_flags -g -Os -w -std=gnu11 -ffunction-sections -fdata-sections -nostdlib
  --param max-inline-insns-single=500 -Dprintf=iprintf)
set(cpp_flags -g -Os -w -std=gnu++11 -ffunction-sections -fdata-sections -nostdlib
  -fno-threadsafe-statics --param max-inline-insns-single=500 -fno-rtti -fno-exceptions)
set(S_flags -g -x assembler-with-cpp)
# -DF_CPU -DARDUINO -DARDUINO_{build.board} -DARDUINO_ARCH_{build.arch}, build.extra_flags
# (-D__SAM3X8E__ -mthumb {build.usb_flags}).
set(board_defines F_CPU=84000000L ARDUINO=${ARDUINO_IDE_VERSION} ARDUINO_SAM_DUE
  ARDUINO_ARCH_SAM __SAM3X8E__ USB_VID=0x2341 USB_PID=0x003e USBCON
  "USB_MANUFACTURER=\"Arduino LLC\"" "USB_PRODUCT=\"Arduino Due\"")
# compiler.libsam.c.flags, then {includes}.
set(system_includes ${SYSTEM}/libsam ${SYSTEM}/CMSIS/CMSIS/Include/ ${SYSTEM}/CMSIS/Device/ATMEL/)

# Every object of the image gets the recipe's flags; nothing else (see arm-none-eabi.cmake).
function(arduino_sam_flags target)
  target_compile_options(${target} PRIVATE ${mcu_flags}
    $<$<COMPILE_LANGUAGE:C>:${c_flags}>
    $<$<COMPILE_LANGUAGE:CXX>:${cpp_flags}>
    $<$<COMPILE_LANGUAGE:ASM>:${S_flags}>)
  target_compile_definitions(${target} PRIVATE ${board_defines})
  target_include_directories(${target} PRIVATE ${system_includes} ${CORE}/cores/arduino ${VARIANT})
endfunction()

# --- core.a: cores/arduino (recursive) and the variant's sources --------------------------------
file(GLOB_RECURSE core_sources CONFIGURE_DEPENDS
  ${CORE}/cores/arduino/*.c ${CORE}/cores/arduino/*.cpp ${CORE}/cores/arduino/*.S)
file(GLOB variant_sources CONFIGURE_DEPENDS ${VARIANT}/*.c ${VARIANT}/*.cpp ${VARIANT}/*.S)
list(SORT core_sources)
add_library(core STATIC ${core_sources} ${variant_sources})
arduino_sam_flags(core)

# --- the sketch and its libraries (objects, linked before the archives) -------------------------
set(SKETCH ${CMAKE_CURRENT_LIST_DIR}/magloc_due/magloc_due.ino)
set(SKETCH_CPP ${CMAKE_CURRENT_BINARY_DIR}/sketch/magloc_due.ino.cpp)
file(READ ${SKETCH} sketch_text)
set(sketch_cpp_text "#include <Arduino.h>\n#line 1 \"${SKETCH}\"\n${sketch_text}")
set(old_text "")
if(EXISTS ${SKETCH_CPP})
  file(READ ${SKETCH_CPP} old_text)
endif()
if(NOT old_text STREQUAL sketch_cpp_text)
  file(WRITE ${SKETCH_CPP} "${sketch_cpp_text}")
endif()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${SKETCH})

file(GLOB_RECURSE spi_sources CONFIGURE_DEPENDS ${CORE}/libraries/SPI/src/*.cpp
  ${CORE}/libraries/SPI/src/*.c)
file(GLOB_RECURSE magloc_core_sources CONFIGURE_DEPENDS
  ${MAGLOC_FIRMWARE_DIR}/MaglocCore/src/*.cpp)
list(SORT spi_sources)
list(SORT magloc_core_sources)

add_executable(magloc_due ${SKETCH_CPP} ${spi_sources} ${magloc_core_sources})
arduino_sam_flags(magloc_due)
target_include_directories(magloc_due PRIVATE ${CORE}/libraries/SPI/src
  ${MAGLOC_FIRMWARE_DIR}/MaglocCore/src)
set_target_properties(magloc_due PROPERTIES SUFFIX ".elf" LINKER_LANGUAGE C)

# recipe.c.combine.pattern. libsam and core.a inside one --start-group/--end-group.
set(ldscript ${VARIANT}/linker_scripts/gcc/flash.ld)
set(libsam ${VARIANT}/libsam_sam3x8e_gcc_rel.a)
string(JOIN " " combine_flags
  "-u _sbrk -u link -u _close -u _fstat -u _isatty -u _lseek -u _read -u _write -u _exit"
  "-u kill -u _getpid")
set(CMAKE_C_LINK_EXECUTABLE
  "<CMAKE_C_COMPILER> -mcpu=cortex-m3 -mthumb -Os -Wl,--gc-sections \"-T${ldscript}\" \
\"-Wl,-Map,magloc_due.map\" -o <TARGET> \"-L${CMAKE_CURRENT_BINARY_DIR}\" -Wl,--cref \
-Wl,--check-sections -Wl,--gc-sections -Wl,--entry=Reset_Handler \
-Wl,--unresolved-symbols=report-all -Wl,--warn-common -Wl,--warn-section-align \
-Wl,--start-group ${combine_flags} <OBJECTS> \"${libsam}\" <LINK_LIBRARIES> -Wl,--end-group \
-lm -lgcc")
target_link_libraries(magloc_due PRIVATE core)
set_property(TARGET magloc_due APPEND PROPERTY LINK_DEPENDS ${ldscript} ${libsam})

# recipe.objcopy.bin.pattern, and recipe.size.pattern for the log.
add_custom_command(TARGET magloc_due POST_BUILD
  COMMAND ${CMAKE_OBJCOPY} -O binary $<TARGET_FILE:magloc_due> magloc_due.bin
  COMMAND ${CMAKE_SIZE} -A $<TARGET_FILE:magloc_due>
  BYPRODUCTS magloc_due.bin magloc_due.map
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
  COMMENT "magloc_due.bin (objcopy -O binary)")
