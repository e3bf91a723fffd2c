# Recording (bus/recording*), array calibration and coil test (issue 5).
magloc_test(recording_test SOURCES ../bus/recording_test.cpp DEPS magloc_bus magloc_lcmtypes fmt::fmt
  LABELS quick TIMEOUT 60)
magloc_test(calib_test SOURCES calibration_test.cpp array_fit_test.cpp coil_test_test.cpp DEPS magloc_calib
  LABELS quick TIMEOUT 120)
