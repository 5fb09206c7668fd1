type: chessboard
rows: 6
cols: 9
square_size_m: 0.040000000000000001
