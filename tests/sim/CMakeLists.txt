# Tests for src/sim: the alternation timing (pure).
magloc_test(sim_study_test SOURCES alternation_timing_test.cpp DEPS magloc_sim LABELS "quick")
