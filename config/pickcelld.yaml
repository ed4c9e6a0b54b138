# pickcelld on the SIMULATED cell: a sim camera renders the work target at known poses, so the
# whole service runs without hardware. Every key is documented in README.md, "Configuration";
# config/real-cell.example.yaml is the commented example for a real cell.
#
#   build/bin/pickcelld --config config/pickcelld.yaml
#   build/bin/pickcell-sim-plc --config config/pickcelld.yaml --commission
#   build/bin/pickcell-sim-plc --config config/pickcelld.yaml --port 1502 --cycles 10
#
# The simulated robot carries a calibration board on its flange (camera.sim.flange_target), so
# the whole commissioning (capture, solve, accept, check, teach) runs from the simulated PLC.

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
    # The board on the simulated robot's flange, shown for capture_sample and check_pose at the
    # flange pose the PLC writes in robot_*. The robot's recorded poses are off by robot_noise
    # (1 sigma per axis), as a real controller's are.
    flange_target:
      target_file: flange-board.yaml
      flange_T_target: {x: -50, y: -75, z: 20, roll: 180, pitch: 0, yaw: 0}
      robot_noise: {mm: 0.05, deg: 0.01}

# Written by `pickcell calibrate`; relative to this file's directory. A calibration accepted
# through commissioning (state_directory/calibration.yaml) takes precedence over it.
calibration: sim-calibration.yaml

# Where commissioning keeps its files (capture sets, accepted calibrations, taught grasps). On a
# cell leave it out: the default /var/lib/pickcell is the systemd unit's StateDirectory.
state_directory: /tmp/pickcell-sim-state

# Calibrating from the robot program (README, "Commissioning a cell").
commissioning:
  target_file: flange-board.yaml
  # The lens as the datasheet gives it; calibrated: false lets the solve refine it.
  camera: {width: 1920, height: 1200, fx: 2400, fy: 2400, cx: 960, cy: 600, calibrated: false}
  min_samples: 15
  drift_warning_mm: 0.5
  drift_warning_deg: 0.1
  # The poses suggested in next_pose_*: from a rough camera pose, the board guess and the reach.
  plan:
    base_T_camera: {x: 500, y: 0, z: 720, roll: 180, pitch: 0, yaw: 90}
    flange_T_target: {x: -50, y: -75, z: 20, roll: 180, pitch: 0, yaw: 0}
    reach: {min: [250, -300, 50], max: [750, 300, 400]}
    count: 60
    # Free border around the board in a planned view: generous, the camera pose is rough.
    margin_px: 150

modbus:
  bind: 127.0.0.1
  port: 1502
  float_word_order: ABCD
  value_encoding: float32
  pose_convention: xyz_mm_rpy_deg
  heartbeat_period_ms: 100
  max_clients: 8

# The read-only status page, /status.json and /metrics (README "Status page and metrics").
http:
  bind: 127.0.0.1
  port: 8080                    # 0 = no status server

# What the camera saw, kept under <state_directory>/records/ (README "Cycle records").
records:
  enabled: true
  max_count: 1000               # records in the ring; the oldest go first
  max_mb: 500                   # MiB of JSON and PNGs together
  keep_successes: 20            # failures always keep their images; the last 20 successes too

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
