# Tests for src/sensors.
magloc_test(sensors_test SOURCES sensors_test.cpp sensor_model_test.cpp
  DEPS magloc_sensors magloc_physics TIMEOUT 60 LABELS quick)
