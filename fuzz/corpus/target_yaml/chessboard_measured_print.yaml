type: chessboard
rows: 6
cols: 9
square_size_m: 0.04
scale_sigma: 0.0005
