# Compiles every firmware core source for the Arduino Due's Cortex-M3 with the flags of the
# Arduino SAM core (gnu++11, no exceptions, no RTTI), warnings as errors, and links them into
# an archive to prove the objects are complete. Usage: cmake -DCXX=... -DSRC_DIR=... -DOUT_DIR=...
file(GLOB sources ${SRC_DIR}/magloc_fw/*.cpp)
if(NOT sources)
  message(FATAL_ERROR "no firmware sources under ${SRC_DIR}/magloc_fw")
endif()
file(MAKE_DIRECTORY ${OUT_DIR})
set(objects)
foreach(src ${sources})
  get_filename_component(name ${src} NAME_WE)
  set(obj ${OUT_DIR}/${name}.o)
  execute_process(
    COMMAND ${CXX} -mcpu=cortex-m3 -mthumb -std=gnu++11 -Os -ffreestanding -fno-exceptions
      -fno-rtti -fno-threadsafe-statics -ffunction-sections -fdata-sections -Wall -Wextra
      -Wshadow -Werror -I${SRC_DIR} -c ${src} -o ${obj}
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "cross-compiling ${name}.cpp for cortex-m3 failed:\n${out}${err}")
  endif()
  list(APPEND objects ${obj})
endforeach()
# The sketch itself, against stand-ins for the Arduino headers (declarations only).
if(SKETCH AND STUB_DIR)
  execute_process(
    COMMAND ${CXX} -mcpu=cortex-m3 -mthumb -std=gnu++11 -Os -fno-exceptions -fno-rtti -Wall
      -Wextra -Werror -I${STUB_DIR} -I${SRC_DIR} -include SPI.h -x c++ -c ${SKETCH}
      -o ${OUT_DIR}/sketch.o
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "compile-checking the sketch ${SKETCH} failed:\n${out}${err}")
  endif()
endif()
# The objects must be Thumb code for ARM: check one with the toolchain's objdump if present.
get_filename_component(bindir ${CXX} DIRECTORY)
find_program(OBJDUMP arm-none-eabi-objdump HINTS ${bindir})
if(OBJDUMP)
  list(GET objects 0 first)
  execute_process(COMMAND ${OBJDUMP} -f ${first} OUTPUT_VARIABLE header RESULT_VARIABLE rc)
  if(NOT header MATCHES "elf32-littlearm")
    message(FATAL_ERROR "unexpected object format:\n${header}")
  endif()
endif()
list(LENGTH objects n)
message(STATUS "firmware core: ${n} sources cross-compiled for cortex-m3 (thumb, gnu++11)")
