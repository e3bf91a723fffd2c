# Tests for src/hw: frame decoder (hand-built and fuzzed), simulated chips, firmware in the loop.
magloc_test(hw_frame_decoder_test SOURCES frame_decoder_test.cpp DEPS magloc_hw TIMEOUT 60
  LABELS quick)
magloc_test(hw_wide_frame_test SOURCES wide_frame_test.cpp DEPS magloc_hw TIMEOUT 60
  LABELS quick)
magloc_test(hw_decoder_fuzz_test SOURCES decoder_fuzz_test.cpp DEPS magloc_hw TIMEOUT 60
  LABELS quick)
magloc_test(hw_sim_hmc5983_test SOURCES sim_hmc5983_test.cpp DEPS magloc_hw TIMEOUT 60
  LABELS quick)
magloc_test(hw_firmware_in_the_loop_test SOURCES firmware_in_the_loop_test.cpp
  DEPS magloc_hw magloc_core magloc_physics TIMEOUT 120 LABELS hil RUN_SERIAL)
# Localize the magnet from the virtual board's stream once the LM localizer exists.
if(EXISTS ${MAGLOC_SOURCE_DIR}/include/magloc/localize/lm_localizer.h)
  target_link_libraries(hw_firmware_in_the_loop_test PRIVATE magloc_localize)
  target_compile_definitions(hw_firmware_in_the_loop_test PRIVATE MAGLOC_HW_TEST_LOCALIZE=1)
endif()
# The two commands end to end as separate processes (the issue's done-when).
magloc_test(hw_cli_virtual_board_test SOURCES cli_virtual_board_test.cpp
  DEPS magloc_core magloc_physics nlohmann_json::nlohmann_json TIMEOUT 60 LABELS "hil;cli"
  RUN_SERIAL)
target_compile_definitions(hw_cli_virtual_board_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(hw_cli_virtual_board_test magloc)
# The live coil test on the virtual board's plant (absent and held magnet), two processes over
# udpm on loopback, then the analysis of its two runs (~25 s).
magloc_test(hw_coil_test_cli_test SOURCES coil_test_cli_test.cpp
  DEPS magloc_core nlohmann_json::nlohmann_json TIMEOUT 120 LABELS "hil;cli;lcm" RUN_SERIAL)
target_compile_definitions(hw_coil_test_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(hw_coil_test_cli_test magloc)
magloc_test(hw_transport_test SOURCES transport_test.cpp DEPS magloc_hw TIMEOUT 30
  LABELS quick)
# `sensors --self-test` against `virtual-board` with a faulty and an absent chip (real pty).
magloc_test(hw_cli_self_test_test SOURCES cli_self_test_test.cpp
  DEPS nlohmann_json::nlohmann_json TIMEOUT 60 LABELS "hil;cli" RUN_SERIAL)
target_compile_definitions(hw_cli_self_test_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(hw_cli_self_test_test magloc)
