# The front end: the wizard's decision tree (pure) and the wizard on a real pty.
magloc_test(app_wizard_test SOURCES wizard_test.cpp ${MAGLOC_SOURCE_DIR}/src/app/wizard.cpp
  DEPS magloc_core LABELS "app;quick")
target_include_directories(app_wizard_test PRIVATE ${MAGLOC_SOURCE_DIR}/include)
magloc_test(app_wizard_pty_test SOURCES wizard_pty_test.cpp DEPS magloc_core util LABELS "app;cli"
  RUN_SERIAL)
target_compile_definitions(app_wizard_pty_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(app_wizard_pty_test magloc)
# The coil model in the loop: physical vs in-place calibrated.
magloc_test(app_coil_model_cli_test SOURCES coil_model_cli_test.cpp
  DEPS nlohmann_json::nlohmann_json TIMEOUT 120 LABELS "app;cli")
target_compile_definitions(app_coil_model_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(app_coil_model_cli_test magloc)
magloc_test(app_sensors_calibration_cli_test SOURCES sensors_calibration_cli_test.cpp
  DEPS magloc_calib nlohmann_json::nlohmann_json TIMEOUT 60 LABELS "hil;app;cli"
  RUN_SERIAL)
target_compile_definitions(app_sensors_calibration_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(app_sensors_calibration_cli_test magloc)
# Hostile input on the real binary: every case ends within seconds with exit 1 or 2.
magloc_test(app_hostile_input_cli_test SOURCES hostile_input_cli_test.cpp
  DEPS magloc_bus magloc_lcmtypes nlohmann_json::nlohmann_json TIMEOUT 300 LABELS "cli;input")
target_compile_definitions(app_hostile_input_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>"
  MAGLOC_SOURCE="${MAGLOC_SOURCE_DIR}")
add_dependencies(app_hostile_input_cli_test magloc)
# Issue 22's last bad inputs: whole-rig checks, alias bombs, fits from nothing.
magloc_test(app_last_bad_inputs_cli_test SOURCES last_bad_inputs_cli_test.cpp
  DEPS magloc_bus magloc_lcmtypes nlohmann_json::nlohmann_json TIMEOUT 300 LABELS "cli;input")
target_compile_definitions(app_last_bad_inputs_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>"
  MAGLOC_SOURCE="${MAGLOC_SOURCE_DIR}")
add_dependencies(app_last_bad_inputs_cli_test magloc)
# `magloc sim study`: two shards of a tiny grid merge to the unsharded run.
magloc_test(app_study_cli_test SOURCES study_cli_test.cpp
  DEPS nlohmann_json::nlohmann_json TIMEOUT 120 LABELS "app;cli")
target_compile_definitions(app_study_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(app_study_cli_test magloc)
# Usage errors name the wrong word and the nearest name ("did you mean").
magloc_test(app_cli_usage_test SOURCES cli_usage_test.cpp TIMEOUT 60 LABELS "cli;input")
target_compile_definitions(app_cli_usage_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>")
add_dependencies(app_cli_usage_test magloc)
