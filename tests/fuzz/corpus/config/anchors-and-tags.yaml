base: &b {x: 1, y: 2, z: 3}
camera: {driver: v4l2, v4l2: {device: /dev/video0, width: 640, height: 480}}
jobs: [{id: 1, target: !!map {type: chessboard, rows: 6, cols: 9, square_mm: 25}, work_T_flange: *b}]
