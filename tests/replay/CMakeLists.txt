# The replay library over logs built in memory, with a fake localizer (pure, fast).
magloc_test(replay_test SOURCES replay_test.cpp DEPS magloc_replay TIMEOUT 60 LABELS quick)
