# The work target of the simulated cell: a small asymmetric circle grid printed on the part.
# Same keys as a dataset's target.yaml. 7 rows (odd), so its point order is never ambiguous.
type: circles_asymmetric
rows: 7
cols: 6
spacing_mm: 18
diameter_mm: 9
