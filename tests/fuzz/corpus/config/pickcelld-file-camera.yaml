camera:
  driver: file
  file: {path: images, loop: true}
modbus: {bind: 0.0.0.0, port: 0, max_clients: 64, idle_timeout_ms: 0, frame_timeout_ms: 1, evict_idle_after_ms: 0, value_encoding: scaled_int32, float_word_order: CDAB, pose_convention: xyz_m_thetau, heartbeat_period_ms: 65535, allowed_clients: [10.0.0.0/8, 127.0.0.1]}
jobs:
  - {id: 65535, name: a, target_file: work-target.yaml, work_T_flange: {matrix: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}}
workspace: {min: [-1, -1, -1], max: [1, 1, 1], max_tilt_deg: 180, tool_down: [0, 0, 1]}
log: {level: debug}
