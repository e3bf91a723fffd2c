# Tests for src/physics: field models against closed forms, brute-force Biot-Savart, limits,
# symmetry, Maxwell's equations, Ceres autodiff, and the shipped coil table against the exact
# evaluator.
magloc_test(physics_test
  SOURCES field_test.cpp dipole_wrench_test.cpp coil_table_test.cpp
  DEPS magloc_physics magloc_core Ceres::ceres
  LABELS physics TIMEOUT 120)

if(MAGLOC_BUILD_BENCHMARKS)
  add_executable(physics_benchmark physics_benchmark.cpp)
  target_link_libraries(physics_benchmark PRIVATE magloc_physics magloc_core
    benchmark::benchmark magloc_warnings)
  # A tiny smoke run keeps the benchmark building and running in ctest.
  add_test(NAME physics_benchmark_smoke
    COMMAND physics_benchmark --benchmark_min_time=0.001 --benchmark_filter=Dipole|Loop)
  set_tests_properties(physics_benchmark_smoke PROPERTIES LABELS "physics;bench" TIMEOUT 60)
endif()

# `magloc field` end to end (runs the built binary).
magloc_test(physics_field_cli_test SOURCES field_cli_test.cpp
  DEPS nlohmann_json::nlohmann_json LABELS "physics;cli" TIMEOUT 120)
target_compile_definitions(physics_field_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(physics_field_cli_test magloc)
