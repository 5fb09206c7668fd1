format: mmcal-ball-distances
format_version: 1
num_balls: 8
distances:
  - {ids: [0, 1], distance_m: 0.53128211576555384, sigma_m: 0.001}
  - {ids: [0, 2], distance_m: 0.53746230865298095, sigma_m: 0.001}
  - {ids: [0, 3], distance_m: 0.38937687668499055, sigma_m: 0.001}
  - {ids: [0, 4], distance_m: 0.71611195843168962, sigma_m: 0.001}
  - {ids: [0, 5], distance_m: 0.93477784686346077, sigma_m: 0.001}
  - {ids: [0, 6], distance_m: 1.0225729653955502, sigma_m: 0.001}
  - {ids: [0, 7], distance_m: 1.0596121628833211, sigma_m: 0.001}
  - {ids: [1, 2], distance_m: 0.43521717018014394, sigma_m: 0.001}
  - {ids: [1, 3], distance_m: 0.6463778483773106, sigma_m: 0.001}
  - {ids: [1, 4], distance_m: 0.74327932875611225, sigma_m: 0.001}
  - {ids: [1, 5], distance_m: 0.66487548920722728, sigma_m: 0.001}
  - {ids: [1, 6], distance_m: 0.96047035844644957, sigma_m: 0.001}
  - {ids: [1, 7], distance_m: 0.61759740668854346, sigma_m: 0.001}
  - {ids: [2, 3], distance_m: 0.34614215875611515, sigma_m: 0.001}
  - {ids: [2, 4], distance_m: 0.34482512837140072, sigma_m: 0.001}
  - {ids: [2, 5], distance_m: 0.59021736712203898, sigma_m: 0.001}
  - {ids: [2, 6], distance_m: 0.77861125277223553, sigma_m: 0.001}
  - {ids: [2, 7], distance_m: 0.71666640532974923, sigma_m: 0.001}
  - {ids: [3, 4], distance_m: 0.39230966541496598, sigma_m: 0.001}
  - {ids: [3, 5], distance_m: 0.82676724975649485, sigma_m: 0.001}
  - {ids: [3, 6], distance_m: 0.86135669575153706, sigma_m: 0.001}
  - {ids: [3, 7], distance_m: 1.0243235549694445, sigma_m: 0.001}
  - {ids: [4, 5], distance_m: 0.5846479836144125, sigma_m: 0.001}
  - {ids: [4, 6], distance_m: 0.58461097266888395, sigma_m: 0.001}
  - {ids: [4, 7], distance_m: 0.84433066343327989, sigma_m: 0.001}
  - {ids: [5, 6], distance_m: 0.42108124854099682, sigma_m: 0.001}
  - {ids: [5, 7], distance_m: 0.35877903911447367, sigma_m: 0.001}
  - {ids: [6, 7], distance_m: 0.7726489351832353, sigma_m: 0.001}
