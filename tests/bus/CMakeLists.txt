# Tests for src/bus: the recording test lives in tests/calib (it grew up with the calibration).
