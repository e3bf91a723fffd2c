# Recording (bus/recording*), array calibration and coil test.
magloc_test(recording_test SOURCES ../bus/recording_test.cpp DEPS magloc_bus magloc_lcmtypes fmt::fmt
  LABELS quick TIMEOUT 60)
magloc_test(calib_test SOURCES calibration_test.cpp array_fit_test.cpp coil_test_test.cpp
  coil_identification_test.cpp localizer_oracle_test.cpp calibrated_sensor_array_test.cpp
  calibration_run_test.cpp
  ../support/autodiff_pose_fit.cpp
  DEPS magloc_calib
  LABELS quick TIMEOUT 120)
magloc_test(calib_cli_test SOURCES calib_cli_test.cpp DEPS nlohmann_json::nlohmann_json
  LABELS "quick;cli" TIMEOUT 120)
target_compile_definitions(calib_cli_test PRIVATE MAGLOC_BIN="$<TARGET_FILE:magloc>"
  MAGLOC_DATA="${MAGLOC_DATA_DIR}")
add_dependencies(calib_cli_test magloc)
