width: 1920
height: 1200
fx: 2400
fy: 2400
cx: 962.5
cy: 598
distortion: [-0.08, 0.05, 0.0004, -0.0003, 0]
calibrated: true
