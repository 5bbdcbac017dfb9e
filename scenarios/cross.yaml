# The paper's experiment on its cross (0.1 mm clearance per side): its direct-insertion
# baseline against its method (blind search, two-stage collection, the candle MLP,
# Algorithm 1's mean), paired trials. scenarios/cross-beyond.yaml adds this project's
# own strategies and the controls.
# Every setting not given here takes the default documented in docs/scenario.md.
name: cross
seed: 1
trials: 30
backend: mujoco
part:
  kind: cross
  clearance_mm: 0.1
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
# The MLP's training: the cross's 0.1 mm clearance wants training inputs
# nearer the manifold than the default +-0.5 mm, and twice the epochs to fit them
# (seed 2, 30 draws: translation MAE 0.108 -> 0.020 mm; docs/results.md).
projection:
  mlp:
    offset_mm: 0.25
    epochs: 30
