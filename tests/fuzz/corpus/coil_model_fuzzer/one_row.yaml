format: magloc-coil-model-1
rows: 1
coils: 3
gain_gauss_per_A: [[1, 2, 3]]
