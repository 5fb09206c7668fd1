format: mmcal-truth
format_version: 1
seed: 1
rig:
  version: 1
  stereo:
    left:
      image_width: 1280
      image_height: 720
      fx: 755.70000000000005
      fy: 749.39999999999998
      cx: 671.29999999999995
      cy: 279.39999999999998
      distortion: [-0.25, 0.050000000000000003, 0.00080000000000000004, -0.0011000000000000001, 0]
    right:
      image_width: 1280
      image_height: 720
      fx: 737.0797
      fy: 738.15650000000005
      cx: 671.29999999999995
      cy: 279.39999999999998
      distortion: [-0.25, 0.050000000000000003, 0.00080000000000000004, -0.0011000000000000001, 0]
    right_from_left:
      rotation_vector_rad: [0.0079000000000000008, 0.0276, -0.019599999999999999]
      translation_m: [-0.119936, -0.00030410000000000002, -0.00082100000000000001]
  lidar:
    angle_min_rad: -2.0923497946760148
    angle_increment_rad: 0.0061359231515425647
    num_beams: 683
    range_min_m: 0.02
    range_max_m: 5.5999999999999996
    scan_time_s: 0.10000000000000001
  servo:
    counts_per_turn: 4096
    servo_from_lidar:
      rotation_vector_rad: [0.013962634015954633, 0, -0.020943951023931949]
      translation_m: [0.0094999999999999998, 0, -0.0073000000000000001]
  left_from_cloud:
    rotation_vector_rad: [1.2115141654682955, -1.2151469100593701, 1.2139359951956801]
    translation_m: [0.059877271234000003, 0.100298296959, -0.029239767728]
world_from_cloud:
  rotation_vector_rad: [0, 0, 0.78539816339744839]
  translation_m: [0.80000000000000004, 0.80000000000000004, 1]
ref_from_cloud:
  rotation_vector_rad: [0.03500000000000001, -0.052000000000000005, 0.070000000000000021]
  translation_m: [0.044999999999999998, -0.029999999999999999, 0.025000000000000001]
ball_radius_m: 0.02
balls:
  - material: ball
    radius_m: 0.02
    centre_in_world_m: [1.98, 1.6000000000000001, 1.2]
    centre_in_cloud_m: [1.4000714267493639, -0.268700576850888, 0.19999999999999996]
  - material: ball
    radius_m: 0.02
    centre_in_world_m: [1.55, 1.98, 0.90000000000000002]
    centre_in_cloud_m: [1.3647160876900366, 0.30405591591021564, -0.099999999999999978]
  - material: ball
    radius_m: 0.02
    centre_in_world_m: [1.7, 1.7, 0.02]
    centre_in_cloud_m: [1.2727922061357853, 2.2204460492503131e-16, -0.97999999999999998]
left_from_board:
  - rotation_vector_rad: [-1.7556904103708357, 1.7533313372704418, -0.72831154247005969]
    translation_m: [0.26879240708989716, -0.10161664506022183, 0.60761564930139689]
  - rotation_vector_rad: [1.324555751329076, -1.0195213761358062, 1.0194296512983096]
    translation_m: [0.05533771935525944, 0.19746228466748539, 0.67824772471361627]
lidar_model:
  noise:
    near_sigma_m: 0.01
    far_relative_sigma: 0.01
    near_limit_m: 1
  noise_added: true
  range_quantum_m: 0.001
  beam_divergence_rad: 0.01
  mixed_pixel_threshold_m: 0.050000000000000003
  materials:
    - {name: wall, range_bias_m: 0, lidar_dark: false}
    - {name: floor, range_bias_m: 0, lidar_dark: false}
    - {name: ball, range_bias_m: 0, lidar_dark: false}
lidar_sweep:
  start_counts: -1024
  end_counts: 1024
  step_counts: 2
  scans_per_stop: 1
  continuous: false
reference_cloud:
  noise_sigma_m: 0.001
  noise_truncation_sigmas: 4
  max_spacing_m: 0.02
ball_distances:
  sigma_m: 0.001
images:
  board_noise_sigma: 2
  scene_noise_sigma: 1.5
