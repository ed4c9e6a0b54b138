type: charuco
squares_x: 8
squares_y: 11
square_mm: 15
marker_mm: 11
dictionary: DICT_5X5_100
