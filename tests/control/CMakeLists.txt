# Tests for src/control: allocation, plant, controller, closed loop in lockstep.
magloc_test(control_test SOURCES allocator_test.cpp plant_test.cpp controller_test.cpp
  DEPS magloc_control magloc_localize TIMEOUT 120 LABELS control)
if(MAGLOC_BUILD_BENCHMARKS)
  add_executable(control_benchmark control_benchmark.cpp)
  target_link_libraries(control_benchmark PRIVATE magloc_control benchmark::benchmark
    magloc_warnings)
  set_target_properties(control_benchmark PROPERTIES RUNTIME_OUTPUT_DIRECTORY
    ${CMAKE_BINARY_DIR}/bin)
endif()
