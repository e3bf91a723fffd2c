# The magloc binary. Each subcommand lives in cmd_<name>.cpp and registers itself in main.cpp.
file(GLOB MAGLOC_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(magloc ${MAGLOC_APP_SOURCES})
target_link_libraries(magloc PRIVATE magloc_core magloc_physics magloc_sensors magloc_localize
  magloc_control magloc_world magloc_runtime magloc_sim magloc_replay magloc_bus magloc_calib magloc_hw CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt
  Threads::Threads magloc_warnings)
if(MAGLOC_BUILD_VIEWER)
  target_link_libraries(magloc PRIVATE magloc_viewer)
  target_compile_definitions(magloc PRIVATE MAGLOC_HAVE_VIEWER=1)
endif()
