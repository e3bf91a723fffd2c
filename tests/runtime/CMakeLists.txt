# The runtime: stages and schedulers over fake devices on simulated clocks (runtime_test,
# threads for the real-time scheduler), and the closed loop in lockstep over the simulated
# world (closed_loop_test, single-threaded).
magloc_test(runtime_test SOURCES runtime_test.cpp DEPS magloc_runtime magloc_world
  LABELS threads TIMEOUT 60)
# The localizer stage's eddy-lag model against closed forms and the sensors' own lag (fast).
magloc_test(lagged_currents_test SOURCES lagged_currents_test.cpp DEPS magloc_runtime
  magloc_physics TIMEOUT 30)
magloc_test(closed_loop_test SOURCES closed_loop_test.cpp DEPS magloc_sim TIMEOUT 120
  LABELS control)
# The real-time scheduler end to end over udpm on loopback (wall clock: realtime, RUN_SERIAL).
magloc_test(realtime_bus_test SOURCES realtime_bus_test.cpp DEPS magloc_sim magloc_runtime
  LABELS "realtime;threads;lcm" TIMEOUT 60 RUN_SERIAL)
# The hardware loop end to end: `magloc virtual-board --plant` and `magloc levitate --sensors
# serial:PTY --coils lcm` as two processes over udpm on loopback (wall clock: realtime; a run
# that fell while missing many deadlines is skipped with the figures).
add_executable(hardware_loop_test hardware_loop_test.cpp)
target_link_libraries(hardware_loop_test PRIVATE nlohmann_json::nlohmann_json GTest::gtest
  GTest::gtest_main magloc_warnings)
set_target_properties(hardware_loop_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
target_compile_definitions(hardware_loop_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(hardware_loop_test magloc)
gtest_discover_tests(hardware_loop_test DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 120 RUN_SERIAL TRUE)
magloc_test_labels(hardware_loop_test "realtime;hil;lcm;cli")
# `magloc replay` of a `magloc demo --in-process --record` log reproduces the live maglev
# estimates to within 1 um (matched by sample time; both on the simulated clock), and a
# replay that takes the frames as instants does not (the control); the same for the
# real-time demo over udpm (wall clock: realtime; a run that fell is skipped).
magloc_test(replay_cli_test SOURCES replay_cli_test.cpp DEPS magloc_bus magloc_lcmtypes
  nlohmann_json::nlohmann_json LABELS "lcm;cli;realtime" TIMEOUT 120)
target_compile_definitions(replay_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(replay_cli_test magloc)
# The replay devices on a simulated clock: event stepping, frame and pose gating, held and
# linear currents.
magloc_test(replay_devices_test SOURCES replay_devices_test.cpp DEPS magloc_runtime
  LABELS quick TIMEOUT 30)
# ScopedThreadFifo: inherited SCHED_FIFO, and liblcm's udpm reader threads started inside it
# (skips where SCHED_FIFO is not permitted, and does nothing in a sanitizer build).
magloc_test(scoped_fifo_test SOURCES scoped_fifo_test.cpp DEPS magloc_runtime
  LABELS "threads;lcm" TIMEOUT 30)
# The lossless recorder of a run (every call from every thread reaches the log; udpm on
# loopback for the forwarding).
magloc_test(recording_outbox_test SOURCES recording_outbox_test.cpp DEPS magloc_runtime
  magloc_bus magloc_lcmtypes LABELS "threads;lcm" TIMEOUT 60)
# The live coil test's driver over fake devices on a simulated clock (single-threaded).
magloc_test(coil_test_drive_test SOURCES coil_test_drive_test.cpp DEPS magloc_runtime
  magloc_calib magloc_physics TIMEOUT 60 LABELS quick)
# Zero on every exit (the ramp, its confirmation on the measured currents, the guard) and the
# amplifier bridge's contract (watchdog, slew, limits, I^2 t, arrival-time application), both
# on a simulated clock.
magloc_test(safe_stop_test SOURCES safe_stop_test.cpp DEPS magloc_runtime LABELS quick TIMEOUT 30)
magloc_test(amplifier_bridge_test SOURCES amplifier_bridge_test.cpp DEPS magloc_runtime
  LABELS quick TIMEOUT 30)
# Zero on every exit and the amplifier bridge's contract, end to end: `magloc virtual-board
# --plant` with `magloc levitate` (its clean end, SIGTERM), this test as an injector (a 4 A
# stream that stops, a command stamped an hour ahead) and `magloc bridge-check` (pass, and the
# gap named against a bridge without its watchdog or its clamp), over udpm on loopback.
add_executable(faults_cli_test faults_cli_test.cpp)
target_link_libraries(faults_cli_test PRIVATE magloc_bus magloc_lcmtypes nlohmann_json::nlohmann_json
  GTest::gtest GTest::gtest_main magloc_warnings)
set_target_properties(faults_cli_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
target_compile_definitions(faults_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(faults_cli_test magloc)
gtest_discover_tests(faults_cli_test DISCOVERY_TIMEOUT 60
  PROPERTIES TIMEOUT 120 RUN_SERIAL TRUE)
magloc_test_labels(faults_cli_test "faults;realtime;hil;lcm;cli")
# The bus current monitor's input checks (udpm on loopback).
magloc_test(lcm_current_monitor_test SOURCES lcm_current_monitor_test.cpp DEPS magloc_runtime
  magloc_bus magloc_lcmtypes LABELS lcm TIMEOUT 30)
