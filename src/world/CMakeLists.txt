# The simulated rig ("the world"): the plant (rigid magnet over the real, perturbed coils), the
# amplifiers, the Optotrak, the IMU and the magnetometer array, built in one place and seen by
# the runtime only through the device interfaces.
magloc_module(world DEPS magloc_devices magloc_control magloc_sensors magloc_physics fmt::fmt
  Threads::Threads)
