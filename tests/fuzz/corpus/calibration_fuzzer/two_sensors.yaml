format: magloc-array-calibration-1
description: seed, two sensors
num_sensors: 2
sensors:
  - index: 0
    rotation_deg: [0.5, -0.25, 1]
    position_offset_mm: [0.1, 0, -0.2]
    offset_gauss: [0.01, -0.02, 0.005]
    gain: [1.02, 0.98, 1]
    quadratic_per_gauss: [0.001, 0, -0.002]
    cubic_per_gauss2: [0, 0.0005, 0]
  - index: 1
    rotation_deg: [0, 0, 0]
    position_offset_mm: [0, 0, 0]
    offset_gauss: [0, 0, 0]
    gain: [1, 1, 1]
    quadratic_per_gauss: [0, 0, 0]
    cubic_per_gauss2: [0, 0, 0]
