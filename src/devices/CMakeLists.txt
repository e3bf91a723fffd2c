# Device interfaces besides SensorArray/Localizer/CoilDriver/Tracker: the clock, the measured
# coil currents, the magnet direction (IMU), the true pose (simulation), and the environment a
# lockstep scheduler advances. Header-only.
magloc_module(devices DEPS magloc_localize magloc_sensors magloc_core)
