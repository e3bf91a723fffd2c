# Tests for src/localize.
magloc_test(localize_test SOURCES localize_test.cpp
  DEPS magloc_localize magloc_physics magloc_sensors TIMEOUT 120 LABELS localize)

# The no-allocation proof compiles the localizer source itself with EIGEN_RUNTIME_NO_MALLOC so
# that every Eigen expression in Solve() is checked (linking magloc_localize would bring in a
# copy compiled without the check).
magloc_test(localize_no_malloc_test
  SOURCES no_malloc_test.cpp ${MAGLOC_SOURCE_DIR}/src/localize/lm_localizer.cpp
  DEPS magloc_sensors magloc_physics Ceres::ceres fmt::fmt TIMEOUT 60)
target_compile_definitions(localize_no_malloc_test PRIVATE EIGEN_RUNTIME_NO_MALLOC)
# Eigen's allocation check is an eigen_assert: keep asserts on in this target.
target_compile_options(localize_no_malloc_test PRIVATE -UNDEBUG)

if(MAGLOC_BUILD_BENCHMARKS)
  add_executable(localize_benchmark localize_benchmark.cpp)
  target_link_libraries(localize_benchmark PRIVATE magloc_localize magloc_physics magloc_sensors
    benchmark::benchmark magloc_warnings)
  set_target_properties(localize_benchmark PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

# The readings CSV of `magloc localize --in`.
magloc_test(readings_csv_test SOURCES readings_csv_test.cpp DEPS magloc_localize TIMEOUT 30
  LABELS "localize;quick")
