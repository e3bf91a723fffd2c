# Tests for src/viewer.
# viewer_test: pure projection maths, message folding and log replay (no OpenGL).
magloc_test(viewer_test SOURCES projection_test.cpp state_test.cpp
  DEPS magloc_viewer magloc_physics)
target_include_directories(viewer_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})

# The known scene as a live publisher or a log writer (the "second process" of the live test).
add_executable(viewer_publish viewer_publish.cpp)
target_link_libraries(viewer_publish PRIVATE magloc_core magloc_physics magloc_lcmtypes
  magloc_warnings)
set_target_properties(viewer_publish PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

# viewer_pixel_test: real OpenGL under Xvfb (Mesa). The test runs itself under xvfb-run, so it
# needs no DISPLAY; its cases are not discovered one by one (discovery would run without X).
find_program(XVFB_RUN xvfb-run)
add_executable(viewer_pixel_test pixel_test.cpp)
target_link_libraries(viewer_pixel_test PRIVATE magloc_viewer magloc_physics PkgConfig::STB
  GTest::gtest GTest::gtest_main magloc_warnings)
target_include_directories(viewer_pixel_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(viewer_pixel_test PRIVATE
  MAGLOC_BIN="$<TARGET_FILE:magloc>" VIEWER_PUBLISH_BIN="$<TARGET_FILE:viewer_publish>")
add_dependencies(viewer_pixel_test magloc viewer_publish)
set_target_properties(viewer_pixel_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
if(XVFB_RUN)
  add_test(NAME viewer_pixel_test
    COMMAND ${XVFB_RUN} -a -s "-screen 0 1920x1080x24" $<TARGET_FILE:viewer_pixel_test>)
  set_tests_properties(viewer_pixel_test PROPERTIES TIMEOUT 180 LABELS "viewer;gl")
else()
  message(STATUS "xvfb-run not found: viewer_pixel_test is built but not registered")
endif()

if(MAGLOC_BUILD_BENCHMARKS)
  add_executable(viewer_benchmark viewer_benchmark.cpp)
  target_link_libraries(viewer_benchmark PRIVATE magloc_viewer magloc_physics benchmark::benchmark
    magloc_warnings)
  target_include_directories(viewer_benchmark PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  set_target_properties(viewer_benchmark PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()
