# Calibration of the simulated cell, in the format `pickcell calibrate` writes (hand-made here:
# base_T_camera is where pickcelld.yaml's sim camera really is (camera.sim.base_T_camera),
# flange_T_target where its board sits on the simulated flange (camera.sim.flange_target), and
# the intrinsics are its lens, so the simulated cell is perfectly calibrated: setpoints match the
# scene's truth, and check_pose agrees with robot_* to within the simulated robot's noise).
format: pickcell-calibration-1
mount: eye_to_hand
base_T_camera:
  xyz_mm_rpy_deg: {x: 500, y: 0, z: 720, roll: 179, pitch: 1.5, yaw: 90}
flange_T_target:
  xyz_mm_rpy_deg: {x: -50, y: -75, z: 20, roll: 180, pitch: 0, yaw: 0}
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
