# Tests for src/sim: the alternation timing, the study's grid, shards and merge (pure), and
# the in-place coil test.
magloc_test(sim_study_test SOURCES alternation_timing_test.cpp study_test.cpp
  in_place_coil_test_test.cpp session_recording_test.cpp
  DEPS magloc_sim LABELS "quick")
