# OpenCV-style chessboard: 10 x 7 squares of 40 mm, i.e. 9 x 6 INNER corners
# (rows + cols odd, so the detector can tell the board's two ends apart).
# Format: docs/targets.md.
type: chessboard
rows: 6              # inner corners along y
cols: 9              # inner corners along x
square_size_m: 0.04  # square edge, metres
