format: mmcal-ball-distances
format_version: 1
num_balls: 3
distances:
  - {ids: [0, 1], distance_m: 0.64646263249979008, sigma_m: 0.001}
  - {ids: [0, 2], distance_m: 1.2183398369367855, sigma_m: 0.001}
  - {ids: [1, 2], distance_m: 0.93585003721424065, sigma_m: 0.001}
