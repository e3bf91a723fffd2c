# Tests for src/bus (added by the issue that builds it).
# Threaded pipeline end to end over udpm on loopback (issue 4).
magloc_test(bus_pipeline_test SOURCES pipeline_test.cpp DEPS magloc_bus magloc_localize
  LABELS lcm TIMEOUT 60 RUN_SERIAL)
