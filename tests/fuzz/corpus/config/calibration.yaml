format: pickcell-calibration-1
mount: eye_to_hand
base_T_camera:
  xyz_mm_rpy_deg: {x: 500, y: 0, z: 720, roll: 179, pitch: 1.5, yaw: 90}
flange_T_target:
  xyz_mm_rpy_deg: {x: 0, y: 0, z: 40, roll: 0, pitch: 0, yaw: 0}
camera:
  width: 1920
  height: 1200
  fx: 2400
  fy: 2400
  cx: 962.5
  cy: 598
  distortion: [-0.08, 0.05, 0.0004, -0.0003, 0]
  calibrated: true
intrinsics_mode: fixed
rms_px: 0.05
