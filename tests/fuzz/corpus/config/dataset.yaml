mount: eye_in_hand
pose_format: xyz_mm_rpy_deg
robot_sigma_mm: 0.05
robot_sigma_deg: 0.01
