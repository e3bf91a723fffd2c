# Tests for src/hw: frame decoder (hand-built and fuzzed), simulated chips, firmware in the loop.
magloc_test(hw_frame_decoder_test SOURCES frame_decoder_test.cpp DEPS magloc_hw TIMEOUT 60)
magloc_test(hw_decoder_fuzz_test SOURCES decoder_fuzz_test.cpp DEPS magloc_hw TIMEOUT 60)
magloc_test(hw_sim_hmc5983_test SOURCES sim_hmc5983_test.cpp DEPS magloc_hw TIMEOUT 60)
magloc_test(hw_firmware_in_the_loop_test SOURCES firmware_in_the_loop_test.cpp
  DEPS magloc_hw magloc_core magloc_physics TIMEOUT 120 LABELS hil)
