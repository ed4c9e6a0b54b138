camera:
  driver: sim
  sim:
    camera:
      width: 1920
      height: 1200
      fx: 2400
      fy: 2400
      cx: 962.5
      cy: 598
      distortion: [-0.08, 0.05, 0.0004, -0.0003, 0]
      calibrated: true
    target_file: work-target.yaml
    base_T_camera: {x: 500, y: 0, z: 720, roll: 179, pitch: 1.5, yaw: 90}
    base_T_targets:
      - {x: 381, y: 34, z: 0, roll: 180, pitch: 0, yaw: 0}
      - {x: 407.3, y: 57.3, z: 5, roll: 180, pitch: 0, yaw: 30}
      - {x: 428.9, y: 15, z: 0, roll: 176, pitch: 3, yaw: -40}
      - {x: 446, y: 31, z: 10, roll: 180, pitch: 0, yaw: 90}
      - {x: 639.6, y: -176.6, z: 0, roll: 183, pitch: -2, yaw: 195}
    blur_sigma_px: 0.6
    noise_sigma: 2.0
    seed: 1
    flange_target:
      target_file: flange-board.yaml
      flange_T_target: {x: -50, y: -75, z: 20, roll: 180, pitch: 0, yaw: 0}
      robot_noise: {mm: 0.05, deg: 0.01}
calibration: sim-calibration.yaml
state_directory: state
commissioning:
  target_file: flange-board.yaml
  camera: {width: 1920, height: 1200, fx: 2400, fy: 2400, cx: 960, cy: 600, calibrated: false}
  min_samples: 15
  drift_warning_mm: 0.5
  drift_warning_deg: 0.1
  plan:
    base_T_camera: {x: 500, y: 0, z: 720, roll: 180, pitch: 0, yaw: 90}
    flange_T_target: {x: -50, y: -75, z: 20, roll: 180, pitch: 0, yaw: 0}
    reach: {min: [250, -300, 50], max: [750, 300, 400]}
    count: 60
    margin_px: 150
modbus:
  bind: 127.0.0.1
  port: 1502
  float_word_order: ABCD
  value_encoding: float32
  pose_convention: xyz_mm_rpy_deg
  heartbeat_period_ms: 100
  max_clients: 8
jobs:
  - id: 1
    name: part top grasp
    target_file: work-target.yaml
    work_T_flange: {x: 99, y: 54, z: -120, roll: 0, pitch: 0, yaw: 0}
  - id: 2
    name: part side grasp, turned 90 deg
    target_file: work-target.yaml
    work_T_flange: {x: 40, y: 54, z: -150, roll: 0, pitch: 0, yaw: 90}
workspace:
  min: [250, -400, 50]
  max: [800, 400, 400]
  max_tilt_deg: 20
cycle:
  grab_timeout_ms: 2000
  max_reprojection_rms_px: 1.0
log:
  level: info
