name: small
sensors:
  - {position_mm: [0, 0, 0], axes: [[1, 0, 0], [0, -1, 0], [0, 0, -1]]}
  - {position_mm: [38, 0, 0]}
  - {position_mm: [0, 38, 0]}
coils:
  defaults: {inner_diameter_mm: 12.5, outer_diameter_mm: 25, height_mm: 27, turns: 1000, resistance_ohm: 8.8, current_limit_A: 4, axis: [0, 0, 1]}
  list:
    - {centre_mm: [0, 0, 28.5]}
    - {centre_mm: [35, 0, 28.5], turns: 500}
magnet: {shape: cylinder, diameter_mm: 6.35, length_mm: 6.35}
workspace: {height_above_coils_mm: [20, 60], xy_radius_mm: 80}
