# pickcelld on a REAL cell: a GigE Vision camera looking down on the parts, a PLC on the cell
# network. Copy to /etc/pickcell/pickcelld.yaml, edit, then check it:
#   pickcelld --config /etc/pickcell/pickcelld.yaml --check
# Every key and its default: README.md, "Configuration". Relative paths are relative to this file.

camera:
  driver: gige                  # file | sim | gige | v4l2
  gige:
    id: "192.168.10.20"         # camera IP, serial or Aravis id; "" = first camera found
    pixel_format: Mono8
    exposure_us: 8000           # short enough that a moving conveyor does not blur
    trigger: software           # each pick request triggers one exposure
    packet_size: 1500           # no jumbo frames on this network
  reconnect:                    # a lost camera is reopened; the cell shows fault meanwhile
    initial_backoff_ms: 250
    max_backoff_ms: 8000
    require_at_start: true      # no camera at start-up: exit 1, systemd restarts the service

# Written by `pickcell calibrate` on the commissioning data set of this cell.
calibration: calibration.yaml

modbus:
  bind: 0.0.0.0                 # or the address of the PLC-side network interface
  port: 502                     # the Modbus standard; the unit grants CAP_NET_BIND_SERVICE
  allowed_clients:              # everything else is disconnected at once
    - 192.168.10.10             # the PLC
    - 192.168.10.0/28           # HMI and service laptop
  max_clients: 4
  idle_timeout_ms: 60000        # frees the slot of a PLC that lost power
  float_word_order: CDAB        # Siemens / many Rockwell PLCs; ABCD for Modicon-style
  value_encoding: float32       # or scaled_int32 (0.001 mm / 0.001 deg per count)
  pose_convention: xyz_mm_rpy_deg   # Fanuc W/P/R, Yaskawa, KUKA A/B/C (yaw/pitch/roll)
  heartbeat_period_ms: 100

# The read-only status page for a phone or laptop at the cell, and /metrics for Prometheus.
http:
  bind: 0.0.0.0                 # or the address of the cell-network interface
  port: 8080                    # 0 = no status server
  allowed_clients:              # everything else is answered 403
    - 192.168.10.0/24

# What the camera saw, kept under <state_directory>/records/ (README "Cycle records").
records:
  enabled: true
  max_count: 1000               # records in the ring; the oldest go first
  max_mb: 500                   # MiB of JSON and PNGs together
  keep_successes: 20            # failures always keep their images; the last 20 successes too

jobs:
  - id: 1
    name: housing, top grasp
    target_file: work-target.yaml   # the marker on the part (keys of target.yaml)
    # The grasp: flange pose in the part's marker frame, from the gripper drawing.
    work_T_flange: {x: 99, y: 54, z: -120, roll: 0, pitch: 0, yaw: 0}
  - id: 2
    name: housing, side grasp
    target:                     # inline form of the same keys
      type: circles_asymmetric
      rows: 7
      cols: 6
      spacing_mm: 18
      diameter_mm: 9
    work_T_flange:              # or as a matrix: 16 numbers, row-major, mm
      matrix: [0, -1, 0, 40,
               1,  0, 0, 54,
               0,  0, 1, -150,
               0,  0, 0, 1]

workspace:                      # setpoints outside are answered outside_workspace
  min: [250, -400, 50]          # flange origin box in the robot base frame, mm
  max: [800, 400, 400]
  max_tilt_deg: 20              # flange z axis vs tool_down
  tool_down: [0, 0, -1]

cycle:
  grab_timeout_ms: 1000
  max_reprojection_rms_px: 0.8

log:
  level: info                   # error | warning | notice | info | debug
