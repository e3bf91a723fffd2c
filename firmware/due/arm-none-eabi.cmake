# CMake toolchain file for the Arduino Due (Atmel SAM3X8E, Cortex-M3) with the GNU Arm
# Embedded toolchain (Debian: gcc-arm-none-eabi, libnewlib-arm-none-eabi). Used by
# firmware/due/CMakeLists.txt (tools/build-due-firmware.sh passes it).
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(MAGLOC_ARM_PREFIX "arm-none-eabi-" CACHE STRING "Cross tool prefix")
find_program(CMAKE_C_COMPILER ${MAGLOC_ARM_PREFIX}gcc REQUIRED)
find_program(CMAKE_CXX_COMPILER ${MAGLOC_ARM_PREFIX}g++ REQUIRED)
set(CMAKE_ASM_COMPILER ${CMAKE_C_COMPILER})
find_program(CMAKE_OBJCOPY ${MAGLOC_ARM_PREFIX}objcopy REQUIRED)
find_program(CMAKE_SIZE ${MAGLOC_ARM_PREFIX}size REQUIRED)
find_program(CMAKE_NM ${MAGLOC_ARM_PREFIX}nm REQUIRED)
find_program(CMAKE_AR ${MAGLOC_ARM_PREFIX}ar REQUIRED)

# Bare metal: the compiler checks cannot link a program without a linker script.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# The Arduino recipe gives every flag itself (firmware/due/CMakeLists.txt): no defaults.
set(CMAKE_C_FLAGS_INIT "")
set(CMAKE_CXX_FLAGS_INIT "")
set(CMAKE_ASM_FLAGS_INIT "")

set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
