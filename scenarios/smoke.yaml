# A tiny scenario for tests: two gear trials with a small hole error.
name: smoke
seed: 3
trials: 2
part:
  kind: gear
  clearance_mm: 0.3
  depth_mm: 8
hole:
  error_xy_mm: 1.0
  error_rotation_deg: 0.5
success:
  time_limit_s: 120
