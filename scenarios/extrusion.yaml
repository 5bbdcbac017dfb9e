# The paper's experiment on its extrusion (1.0 mm clearance per side): its direct-insertion
# baseline against its method (blind search, two-stage collection, the candle MLP,
# Algorithm 1's mean), paired trials. scenarios/extrusion-beyond.yaml adds this project's
# own strategies and the controls.
# Every setting not given here takes the default documented in docs/scenario.md.
name: extrusion
seed: 1
trials: 30
backend: mujoco
part:
  kind: extrusion
  clearance_mm: 1.0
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
manifold_policy:
  collect:
    # Stage 2 swings 10 deg, not 7: 10 mm deep the 1.0 mm clearance leaves about +-6 deg
    # of tilt, and 7 deg reached both walls in only 56 % of the registered trials (seed 2:
    # 0.29 deg rotation MAE; 10 deg: 100 %, 0.01 deg). docs/results.md.
    oscillation:
      - {amplitude_deg: [3.0, 3.0, 3.0], frequency_hz: [0.4, 0.55, 0.3]}
      - {amplitude_deg: [10.0, 10.0, 10.0], frequency_hz: [0.4, 0.55, 0.3]}
