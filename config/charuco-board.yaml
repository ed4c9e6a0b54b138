# A ChArUco calibration board (OpenCV's layout): 8 x 11 squares of 15 mm with 11 mm DICT_5X5_100
# markers in the white squares; 7 x 10 = 70 inner corners, 44 markers, 120 x 165 mm of squares.
# Print it with OpenCV's cv::aruco::CharucoBoard::create(8, 11, 15, 11, DICT_5X5_100) and draw().
type: charuco
squares_x: 8
squares_y: 11
square_mm: 15
marker_mm: 11
dictionary: DICT_5X5_100
