# Tests for src/bus (added by the issue that builds it).
# Threaded pipeline end to end over udpm on loopback (issue 4).
magloc_test(bus_pipeline_test SOURCES pipeline_test.cpp DEPS magloc_bus magloc_localize
  LABELS lcm TIMEOUT 60 RUN_SERIAL)
# Hostile logs through the real binary (export, replay).
magloc_test(bus_log_cli_test SOURCES log_cli_test.cpp DEPS magloc_bus magloc_lcmtypes
  LABELS "lcm;cli" TIMEOUT 60)
target_compile_definitions(bus_log_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(bus_log_cli_test magloc)
