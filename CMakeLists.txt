cmake_minimum_required(VERSION 3.25)
project(magloc VERSION 0.1.0 LANGUAGES C CXX)

# magloc: magnetic localization of a levitated permanent magnet (see README.md).
# Layout: include/magloc/<module>/ (public headers), src/<module>/ (one library per module),
# tests/<module>/ (gtest, mirrors src), firmware/ (Arduino Due core + sketch), lcm/ (bus types).

option(MAGLOC_BUILD_TESTS "Build the ctest suite" ON)
option(MAGLOC_BUILD_BENCHMARKS "Build Google Benchmark targets" ON)
option(MAGLOC_BUILD_VIEWER "Build the GLFW/OpenGL viewer" ON)
# Sanitizer and fuzzing builds (presets asan, tsan, fuzz in CMakePresets.json; README "Testing").
set(MAGLOC_SANITIZER "" CACHE STRING
  "Instrument everything: address (ASan + UBSan, no recovery), thread (TSan), or empty")
set(MAGLOC_TEST_LABELS "" CACHE STRING
  "Regex over ctest labels: target magloc_selected_tests builds the tests whose labels match")
set(MAGLOC_TEST_EXCLUDE_LABELS "" CACHE STRING
  "Regex over ctest labels: a test with a matching label is left out of magloc_selected_tests")
set(MAGLOC_TEST_TIMEOUT_SCALE 1 CACHE STRING "Multiplies every magloc_test TIMEOUT (sanitizers)")
option(MAGLOC_BUILD_FUZZERS "Build the libFuzzer targets in tests/fuzz (clang only)" OFF)
# MAGLOC_BUILD_PYTHON (the `magloc` Python module, python/) is defined below: default ON when
# Python 3 with its headers and pybind11 are found, OFF in sanitizer builds (an
# instrumented module cannot load into an uninstrumented python3).

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  # base_dir = the source tree: paths become relative, so a second clone or worktree of the
  # same sources hits the cache (no absolute source path is compiled into any object).
  # nohashdir: with -g (the sanitizer and fuzz presets) ccache would otherwise hash the build
  # folder, and a clone at another path would compile them all again (the debug info's
  # working directory may then name the first clone's folder).
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR}
    CCACHE_NOHASHDIR=1 ${CCACHE_PROGRAM})
  set(CMAKE_C_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${CMAKE_SOURCE_DIR}
    CCACHE_NOHASHDIR=1 ${CCACHE_PROGRAM})
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

if(MAGLOC_SANITIZER STREQUAL "address")
  # float-cast-overflow is not part of GCC's -fsanitize=undefined (it is of clang's).
  set(MAGLOC_SANITIZE_FLAGS -fsanitize=address,undefined,float-cast-overflow
    -fno-sanitize-recover=all)
elseif(MAGLOC_SANITIZER STREQUAL "thread")
  set(MAGLOC_SANITIZE_FLAGS -fsanitize=thread)
elseif(NOT MAGLOC_SANITIZER STREQUAL "")
  message(FATAL_ERROR "MAGLOC_SANITIZER: '${MAGLOC_SANITIZER}' is not address, thread or empty")
endif()
# Debug information for the sanitizers' reports: -g1 (line tables, enough for a report's stack)
# compiles noticeably faster than -g on this code's Eigen/Ceres templates.
set(MAGLOC_SANITIZE_DEBUG_FLAG "-g" CACHE STRING "Debug-info flag of sanitizer builds (-g, -g1)")
if(MAGLOC_SANITIZE_FLAGS)
  add_compile_options(${MAGLOC_SANITIZE_FLAGS} -fno-omit-frame-pointer
    ${MAGLOC_SANITIZE_DEBUG_FLAG})
  add_link_options(${MAGLOC_SANITIZE_FLAGS})
endif()
if(MAGLOC_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "MAGLOC_BUILD_FUZZERS needs clang (libFuzzer): use the fuzz preset")
  endif()
  if(NOT MAGLOC_SANITIZER STREQUAL "address")
    message(FATAL_ERROR "MAGLOC_BUILD_FUZZERS runs under ASan + UBSan: set MAGLOC_SANITIZER=address")
  endif()
  # Coverage feedback for libFuzzer in every library; the fuzz targets link -fsanitize=fuzzer.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Warnings on and clean. Third-party headers come in as SYSTEM includes.
add_library(magloc_warnings INTERFACE)
target_compile_options(magloc_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
  -Wno-deprecated-declarations)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
find_program(LCM_GEN lcm-gen REQUIRED)

# Python bindings. The in-tree build uses Debian's python3 (tools/install-deps.sh gives it
# numpy, scipy, pytest, matplotlib) unless -DPython3_EXECUTABLE says otherwise; under
# scikit-build-core (`pip install .`) the interpreter doing the install is used.
if(NOT DEFINED SKBUILD AND NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 3.9 COMPONENTS Interpreter Development.Module QUIET)
set(MAGLOC_PYTHON_DEFAULT OFF)
if(Python3_FOUND)
  find_package(pybind11 2.10 CONFIG QUIET)
  if(pybind11_FOUND AND MAGLOC_SANITIZER STREQUAL "" AND NOT MAGLOC_BUILD_FUZZERS)
    set(MAGLOC_PYTHON_DEFAULT ON)
  endif()
endif()
option(MAGLOC_BUILD_PYTHON "Build the magloc Python module (python/)" ${MAGLOC_PYTHON_DEFAULT})
if(MAGLOC_BUILD_PYTHON AND NOT pybind11_FOUND)
  message(FATAL_ERROR "MAGLOC_BUILD_PYTHON: needs Python 3 headers and pybind11 "
    "(Debian: python3-dev pybind11-dev; tools/install-deps.sh installs them)")
endif()

set(MAGLOC_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(MAGLOC_MODELS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/models)
set(MAGLOC_DATA_DIR ${CMAKE_CURRENT_SOURCE_DIR}/data)

# Every module adds `magloc_<module>` with its public headers under include/.
# Sources are every .cpp in src/<module>/ (so adding a file needs no CMake edit).
function(magloc_module name)
  cmake_parse_arguments(M "" "" "DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  if(srcs)
    add_library(magloc_${name} STATIC ${srcs})
    target_include_directories(magloc_${name} PUBLIC ${MAGLOC_SOURCE_DIR}/include)
    target_link_libraries(magloc_${name} PUBLIC ${M_DEPS} PRIVATE magloc_warnings)
    if(MAGLOC_BUILD_PYTHON)
      # Linked into the Python extension (a shared object) as well as the executables.
      # No semantic interposition: -fPIC code keeps inlining its own global functions.
      set_target_properties(magloc_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
      target_compile_options(magloc_${name} PRIVATE
        $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-semantic-interposition>)
    endif()
  else()
    add_library(magloc_${name} INTERFACE)
    target_include_directories(magloc_${name} INTERFACE ${MAGLOC_SOURCE_DIR}/include)
    target_link_libraries(magloc_${name} INTERFACE ${M_DEPS})
  endif()
endfunction()

# Sanitizer builds build only the tests their label set selects and their exclude set does not
# (target magloc_selected_tests; the asan and tsan presets exclude `cli`, the tests that run the
# whole magloc binary, to keep the sanitizer stages inside the CI budget).
# magloc_test() calls this; a test registered with plain add_test() whose labels may be in a
# sanitizer set calls magloc_select_for_labels(<its executable target> <its labels>...).
function(magloc_select_for_labels target)
  if(NOT MAGLOC_TEST_LABELS)
    return()
  endif()
  if(MAGLOC_TEST_EXCLUDE_LABELS)
    foreach(label IN LISTS ARGN)
      if(label MATCHES "^(${MAGLOC_TEST_EXCLUDE_LABELS})$")
        return()
      endif()
    endforeach()
  endif()
  foreach(label IN LISTS ARGN)
    if(label MATCHES "^(${MAGLOC_TEST_LABELS})$")
      set_property(GLOBAL APPEND PROPERTY MAGLOC_SELECTED_TESTS ${target})
      return()
    endif()
  endforeach()
endfunction()

if(MAGLOC_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # magloc_test_labels(target "a;b;c"): every ctest test discovered in `target` gets all the
  # labels. (gtest_discover_tests passes its PROPERTIES on as one flat list, so LABELS "a;b"
  # there sets LABELS a and a bogus property b, however it is escaped; this script runs after
  # the discovered tests' own and labels them by the list the discovery leaves, TARGET_TESTS.)
  function(magloc_test_labels target labels)
    if(NOT labels)
      return()
    endif()
    set(script "${CMAKE_CURRENT_BINARY_DIR}/${target}_labels.cmake")
    file(WRITE "${script}"
      "if(${target}_TESTS)\n  set_tests_properties(\${${target}_TESTS} PROPERTIES LABELS \"${labels}\")\nendif()\n")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${script}")
  endfunction()
  # magloc_test(name SOURCES ... DEPS ...) -> one gtest executable registered with ctest.
  function(magloc_test name)
    # RUN_SERIAL: real-time tests (threads paced by the clock, udpm) run alone, so that a busy
    # neighbour cannot starve them and two of them cannot talk on one multicast group.
    cmake_parse_arguments(T "RUN_SERIAL" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
    add_executable(${name} ${T_SOURCES})
    target_link_libraries(${name} PRIVATE ${T_DEPS} GTest::gtest GTest::gtest_main magloc_warnings)
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
    if(NOT T_TIMEOUT)
      set(T_TIMEOUT 300)
    endif()
    math(EXPR T_TIMEOUT "${T_TIMEOUT} * ${MAGLOC_TEST_TIMEOUT_SCALE}")
    magloc_select_for_labels(${name} ${T_LABELS})
    # A GTEST_SKIP (a real-time test on a starved machine, a missing device) shows in ctest as
    # skipped with its reason, not as passed.
    set(props TIMEOUT ${T_TIMEOUT} SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
    if(T_RUN_SERIAL)
      list(APPEND props RUN_SERIAL TRUE)
    endif()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${props})
    magloc_test_labels(${name} "${T_LABELS}")  # after the discovery's own script
  endfunction()
endif()

if(MAGLOC_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

add_subdirectory(lcm)
if(MAGLOC_SANITIZER STREQUAL "address")
  # LCM's C++ header (lcm-cpp-impl.hpp, cb_func) static_casts the subscription from a void*
  # that GCC's -fsanitize=vptr cannot see the dynamic type of: a false positive in third-party
  # code on every received message. Everything that includes LCM's headers gets no vptr check.
  target_compile_options(magloc_lcmtypes INTERFACE -fno-sanitize=vptr)
endif()
add_subdirectory(src)
add_subdirectory(firmware)
add_subdirectory(tools)
if(MAGLOC_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(MAGLOC_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(MAGLOC_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
if(MAGLOC_BUILD_TESTS AND MAGLOC_TEST_LABELS)
  get_property(selected GLOBAL PROPERTY MAGLOC_SELECTED_TESTS)
  add_custom_target(magloc_selected_tests)
  if(selected)
    add_dependencies(magloc_selected_tests ${selected})
  endif()
  list(LENGTH selected n)
  message(STATUS "magloc: ${n} test executables match labels '${MAGLOC_TEST_LABELS}'")
endif()
