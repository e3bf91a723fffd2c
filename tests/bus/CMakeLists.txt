# Tests for src/bus (the recording test lives in tests/calib, where it grew up).
# Hostile logs through the real binary (export, replay).
magloc_test(bus_log_cli_test SOURCES log_cli_test.cpp DEPS magloc_bus magloc_lcmtypes
  LABELS "lcm;cli" TIMEOUT 60)
target_compile_definitions(bus_log_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(bus_log_cli_test magloc)
# The typed bus on memq: decoding and handler faults are counted, never thrown through LCM.
magloc_test(lcm_bus_test SOURCES lcm_bus_test.cpp DEPS magloc_bus magloc_lcmtypes
  LABELS "lcm;quick" TIMEOUT 30)
