# Tests for src/bus (the recording test lives in tests/calib, where it grew up).
# Hostile logs through the real binary (export, replay).
magloc_test(bus_log_cli_test SOURCES log_cli_test.cpp DEPS magloc_bus magloc_lcmtypes
  LABELS "lcm;cli" TIMEOUT 60)
target_compile_definitions(bus_log_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(bus_log_cli_test magloc)
# The typed bus on memq: decoding and handler faults are counted, never thrown through LCM.
magloc_test(lcm_bus_test SOURCES lcm_bus_test.cpp DEPS magloc_bus magloc_lcmtypes
  LABELS "lcm;quick" TIMEOUT 30)
# Live recordings: atomic replacement of the target, early ends kept as .partial, full disk.
magloc_test(live_log_test SOURCES live_log_test.cpp DEPS magloc_bus magloc_lcmtypes
  LABELS "lcm;quick" TIMEOUT 30)
# `magloc record --source lcm:URL` over udpm on loopback: clean stop on SIGINT, nothing
# recorded = exit 1 with the old log untouched.
magloc_test(record_cli_test SOURCES record_cli_test.cpp DEPS magloc_bus magloc_lcmtypes
  LABELS "lcm;cli" TIMEOUT 120)
target_compile_definitions(record_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(record_cli_test magloc)
