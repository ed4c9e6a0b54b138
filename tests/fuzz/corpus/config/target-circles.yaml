type: circles_asymmetric
rows: 7
cols: 6
spacing_mm: 18
diameter_mm: 9
