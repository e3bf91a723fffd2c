# One library per module, in data-flow order (DESIGN.md, "Architecture").
add_subdirectory(core)      # units, poses, rig model and its loader
add_subdirectory(physics)   # dipole, loop, thick coil, cylinder, coil table, G, A(pose)
add_subdirectory(sensors)   # SensorArray interface, sensor specs, simulated array
add_subdirectory(localize)  # Localizer interface, LM localizers, cold start
add_subdirectory(estimate)  # rigid-body Kalman filter with bias states and history
add_subdirectory(calib)     # array calibration, coil test, simulated sessions
add_subdirectory(control)   # PD controller, allocation, plant, coil dynamics, watchdog
add_subdirectory(devices)   # device interfaces: clock, current monitor, IMU, truth, environment
add_subdirectory(world)     # the simulated rig behind the device interfaces
add_subdirectory(bus)       # LCM interface, message conversions, recording
add_subdirectory(runtime)   # the closed loop: stages, lockstep and real-time schedulers, LCM devices
add_subdirectory(sim)       # a simulated levitation run: world + localizers + runtime
add_subdirectory(replay)    # a recorded log through the runtime: replay devices, scores
add_subdirectory(hw)        # frame codec, serial and libusb transports, hardware array
if(MAGLOC_BUILD_VIEWER)
  add_subdirectory(viewer)  # GLFW/OpenGL projections
endif()
add_subdirectory(app)       # the magloc binary: subcommands, wizard, threads
