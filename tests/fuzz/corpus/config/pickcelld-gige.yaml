camera:
  driver: gige
  gige:
    id: "192.168.10.20"
    pixel_format: Mono8
    exposure_us: 8000
    trigger: software
    packet_size: 1500
  reconnect:
    initial_backoff_ms: 250
    max_backoff_ms: 8000
    require_at_start: true
calibration: sim-calibration.yaml
modbus:
  bind: 0.0.0.0
  port: 502
  allowed_clients:
    - 192.168.10.10
    - 192.168.10.0/28
  max_clients: 4
  idle_timeout_ms: 60000
  float_word_order: CDAB
  value_encoding: float32
  pose_convention: xyz_mm_rpy_deg
  heartbeat_period_ms: 100
jobs:
  - id: 1
    name: housing, top grasp
    target_file: work-target.yaml
    work_T_flange: {x: 99, y: 54, z: -120, roll: 0, pitch: 0, yaw: 0}
  - id: 2
    name: housing, side grasp
    target:
      type: circles_asymmetric
      rows: 7
      cols: 6
      spacing_mm: 18
      diameter_mm: 9
    work_T_flange:
      matrix: [0, -1, 0, 40,
               1,  0, 0, 54,
               0,  0, 1, -150,
               0,  0, 0, 1]
workspace:
  min: [250, -400, 50]
  max: [800, 400, 400]
  max_tilt_deg: 20
  tool_down: [0, 0, -1]
cycle:
  grab_timeout_ms: 1000
  max_reprojection_rms_px: 0.8
log:
  level: info
