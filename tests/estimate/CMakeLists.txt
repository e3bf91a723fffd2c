# Tests for src/estimate: the rigid-body Kalman filter.
magloc_test(estimate_test SOURCES rigid_body_estimator_test.cpp DEPS magloc_estimate TIMEOUT 60)
