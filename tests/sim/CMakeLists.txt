# Tests for src/sim: the alternation timing and the study's grid, shards and merge (pure).
magloc_test(sim_study_test SOURCES alternation_timing_test.cpp study_test.cpp
  DEPS magloc_sim LABELS "quick")
