# Firmware: the portable core (firmware/MaglocCore, an Arduino library with no Arduino headers)
# built for the host, where src/hw's simulated chips stand in for the hardware; plus the Due
# sketch (firmware/due/magloc_due). The flashable Due image is its own CMake project with the
# cross toolchain (firmware/due/CMakeLists.txt, tools/build-due-firmware.sh); the ctest
# firmware_due_image in tests/firmware builds and checks it.
set(MAGLOC_FIRMWARE_CORE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/MaglocCore/src CACHE INTERNAL "")
file(GLOB MAGLOC_FIRMWARE_CORE_SOURCES CONFIGURE_DEPENDS ${MAGLOC_FIRMWARE_CORE_DIR}/magloc_fw/*.cpp)
set(MAGLOC_FIRMWARE_CORE_SOURCES ${MAGLOC_FIRMWARE_CORE_SOURCES} CACHE INTERNAL "")
add_library(magloc_firmware_core STATIC ${MAGLOC_FIRMWARE_CORE_SOURCES})
target_include_directories(magloc_firmware_core PUBLIC ${MAGLOC_FIRMWARE_CORE_DIR})
target_link_libraries(magloc_firmware_core PRIVATE magloc_warnings)
