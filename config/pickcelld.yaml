# pickcelld on the SIMULATED cell: a sim camera renders the work target at known poses, so the
# whole service runs without hardware. Every key is documented in README.md, "Configuration";
# config/real-cell.example.yaml is the commented example for a real cell.
#
#   build/bin/pickcelld --config config/pickcelld.yaml
#   build/bin/pickcell-sim-plc --config config/pickcelld.yaml --port 1502 --cycles 10

camera:
  driver: sim
  sim:
    # The lens; must be the one in sim-calibration.yaml (the simulated cell is calibrated).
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
    # Where the camera really is; sim-calibration.yaml holds the same base_T_camera.
    base_T_camera: {x: 500, y: 0, z: 720, roll: 179, pitch: 1.5, yaw: 90}
    # The part on the table (z = 0), one pose per grab, in turn. Target z points into the table.
    base_T_targets:
      - {x: 381, y: 34, z: 0, roll: 180, pitch: 0, yaw: 0}
      - {x: 407.3, y: 57.3, z: 5, roll: 180, pitch: 0, yaw: 30}
      - {x: 428.9, y: 15, z: 0, roll: 176, pitch: 3, yaw: -40}
      - {x: 446, y: 31, z: 10, roll: 180, pitch: 0, yaw: 90}
      - {x: 639.6, y: -176.6, z: 0, roll: 183, pitch: -2, yaw: 195}
    blur_sigma_px: 0.6
    noise_sigma: 2.0
    seed: 1

# Written by `pickcell calibrate`; relative to this file's directory.
calibration: sim-calibration.yaml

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
    # Flange 120 mm above the grid centre, tool z into the part (down).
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
