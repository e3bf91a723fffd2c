# The closed-loop runtime: the stages (sensor source -> calibration -> localizers -> controller
# (estimator, allocator) -> coil driver, plus the tracker), wired once over the device
# interfaces, and the two schedulers (lockstep on a simulated clock; threaded real time), plus
# the LCM devices (coil driver, tracker, current monitor, truth, outbox).
magloc_module(runtime DEPS magloc_devices magloc_control magloc_localize magloc_sensors magloc_calib
  magloc_bus magloc_lcmtypes fmt::fmt Threads::Threads)
