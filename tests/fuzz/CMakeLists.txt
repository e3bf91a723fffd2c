# libFuzzer targets (clang, ASan + UBSan), built by the `fuzz` preset: target magloc_fuzzers.
# Each runs in ctest for MAGLOC_FUZZ_SECONDS (label `fuzz`), from its seed corpus in
# corpus/<name>/ (in git) plus a working corpus in the build tree that grows between runs.
# A finding is written to <build>/tests/fuzz/artifacts/<name>-crash-... and fails the test;
# reproduce it with `build-fuzz/tests/fuzz/<name> <that file>`.
set(MAGLOC_FUZZ_SECONDS 30 CACHE STRING "Seconds each fuzz target runs in ctest")
add_custom_target(magloc_fuzzers)

# magloc_fuzzer(name SOURCES ... DEPS ... [MAX_LEN bytes] [DICT file])
function(magloc_fuzzer name)
  cmake_parse_arguments(F "" "MAX_LEN;DICT" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  target_link_libraries(${name} PRIVATE ${F_DEPS} magloc_warnings)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  add_dependencies(magloc_fuzzers ${name})
  set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus/${name})
  set(artifacts ${CMAKE_CURRENT_BINARY_DIR}/artifacts)
  file(MAKE_DIRECTORY ${work} ${artifacts})
  set(args -seed=1 -max_total_time=${MAGLOC_FUZZ_SECONDS} -timeout=10 -rss_limit_mb=2048
    -print_final_stats=1 -artifact_prefix=${artifacts}/${name}-)
  if(F_MAX_LEN)
    list(APPEND args -max_len=${F_MAX_LEN})
  endif()
  if(F_DICT)
    list(APPEND args -dict=${CMAKE_CURRENT_SOURCE_DIR}/${F_DICT})
  endif()
  add_test(NAME ${name} COMMAND ${name} ${args} ${work} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  math(EXPR timeout "${MAGLOC_FUZZ_SECONDS} * 3 + 60")
  set_tests_properties(${name} PROPERTIES LABELS fuzz TIMEOUT ${timeout})
endfunction()

magloc_fuzzer(frame_decoder_fuzzer SOURCES frame_decoder_fuzzer.cpp DEPS magloc_hw
  MAX_LEN 4096)
magloc_fuzzer(rig_fuzzer SOURCES rig_fuzzer.cpp DEPS magloc_core MAX_LEN 8192 DICT yaml.dict)
magloc_fuzzer(calibration_fuzzer SOURCES calibration_fuzzer.cpp DEPS magloc_calib
  MAX_LEN 16384 DICT yaml.dict)
magloc_fuzzer(coil_model_fuzzer SOURCES coil_model_fuzzer.cpp DEPS magloc_calib MAX_LEN 8192
  DICT yaml.dict)
magloc_fuzzer(lcm_log_fuzzer SOURCES lcm_log_fuzzer.cpp DEPS magloc_bus MAX_LEN 8192)
magloc_fuzzer(csv_fuzzer SOURCES csv_fuzzer.cpp DEPS magloc_localize MAX_LEN 8192)
