# Kalibr's standard 6 x 6 AprilGrid (tag36h11, ids 0..35): 88 mm tags with
# gaps of 0.3 * 88 mm = 26.4 mm. Measure your print and correct tag_size_m.
# Format: docs/targets.md.
type: aprilgrid
rows: 6               # tags along y
cols: 6               # tags along x
tag_size_m: 0.088     # black tag edge (not counting the white border), metres
tag_spacing: 0.3      # gap between tags / tag_size_m
tag_family: tag36h11  # the only family supported
