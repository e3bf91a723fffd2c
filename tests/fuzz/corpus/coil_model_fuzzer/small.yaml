# magloc empirical coil model: gain_gauss_per_A[row][coil], rows = sensor-major axes
format: magloc-coil-model-1
description: seed, 6 rows x 2 coils
rows: 6
coils: 2
baseline_gauss: [0.1, -0.2, 0.45, 0, 0.01, -0.3]
gain_gauss_per_A:
  - [0.012, -0.0031]
  - [0.0004, 0.0021]
  - [-0.23, 0.011]
  - [0.0019, 0.0177]
  - [-0.0052, 0.0006]
  - [0.0101, -0.19]
