# The calibration board on the simulated robot's flange: an asymmetric circle grid, 4 x 11
# circles (OpenCV's layout), 15 mm pitch, 9 mm circles; about 105 x 150 mm of features.
type: circles_asymmetric
rows: 11
cols: 4
spacing_mm: 15
diameter_mm: 9
