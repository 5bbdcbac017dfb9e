# The paper's experiment on its gear (0.3 mm clearance per side): its direct-insertion
# baseline against its method (blind search, two-stage collection, the candle MLP,
# Algorithm 1's mean), paired trials. scenarios/gear-beyond.yaml adds this project's
# own strategies and the controls.
# Every setting not given here takes the default documented in docs/scenario.md.
name: gear
seed: 1
trials: 30
backend: mujoco
part:
  kind: gear
  clearance_mm: 0.3
  depth_mm: 15
hole:
  position_m: [0.55, 0.0, 0.10]
  error_xy_mm: 5.0
  error_rotation_deg: 5.0
success:
  depth_tolerance_mm: 0.5
  time_limit_s: 120
  jam_force_n: 60
policies: [direct, manifold]
