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
  translation_m: [2.6000000000000001, 1.6000000000000001, 1.05]
ref_from_cloud:
  rotation_vector_rad: [0.03500000000000001, -0.052000000000000005, 0.070000000000000021]
  translation_m: [0.044999999999999998, -0.029999999999999999, 0.025000000000000001]
ball_radius_m: 0.02
balls:
  - material: ball_orange
    radius_m: 0.02
    centre_in_world_m: [3.98, 2.2999999999999998, 1.45]
    centre_in_cloud_m: [1.4707821048680185, -0.48083261120685217, 0.39999999999999991]
  - material: ball_white
    radius_m: 0.02
    centre_in_world_m: [3.98, 2.5499999999999998, 0.97999999999999998]
    centre_in_cloud_m: [1.6475588001646551, -0.30405591591021519, -0.070000000000000062]
  - material: ball_orange
    radius_m: 0.02
    centre_in_world_m: [3.98, 2.8199999999999998, 1.3200000000000001]
    centre_in_cloud_m: [1.838477631085023, -0.11313708498984743, 0.27000000000000002]
  - material: ball_white
    radius_m: 0.02
    centre_in_world_m: [3.98, 2.6499999999999999, 1.6200000000000001]
    centre_in_cloud_m: [1.7182694782833106, -0.23334523779156058, 0.57000000000000006]
  - material: ball_white
    radius_m: 0.02
    centre_in_world_m: [3.7799999999999998, 2.98, 1.55]
    centre_in_cloud_m: [1.8101933598375619, 0.14142135623730934, 0.5]
  - material: ball_orange
    radius_m: 0.02
    centre_in_world_m: [3.48, 2.98, 1.05]
    centre_in_cloud_m: [1.5980613254815981, 0.35355339059327362, 0]
  - material: ball_white
    radius_m: 0.02
    centre_in_world_m: [3.2200000000000002, 2.98, 1.3799999999999999]
    centre_in_cloud_m: [1.4142135623730954, 0.53740115370177588, 0.32999999999999985]
  - material: ball_orange
    radius_m: 0.02
    centre_in_world_m: [3.6200000000000001, 2.98, 0.71999999999999997]
    centre_in_cloud_m: [1.6970562748477147, 0.25455844122715698, -0.33000000000000007]
left_from_board:
  - rotation_vector_rad: [-0.28284150535804764, -0.28265851144975762, -0.3023073925370271]
    translation_m: [0.080200895528917182, 0.070700970119854878, 0.4997870617736595]
  - rotation_vector_rad: [0.42219745743364478, 0.54123691493689585, -0.198502770410626]
    translation_m: [-0.078751299946374531, 0.032247085450670232, 0.68543731045602341]
  - rotation_vector_rad: [0.67982778818585665, 0.12971393515956028, -0.25080212614207736]
    translation_m: [-0.040895027660188377, 0.0078461313351179118, 0.65177604709483372]
  - rotation_vector_rad: [-0.63585336403462234, -0.26145477562797864, 0.11209215205693293]
    translation_m: [0.031938532405779374, -0.14723184340352202, 0.74781951296427263]
  - rotation_vector_rad: [0.02967233172554648, 0.60575897447708427, 0.12822445722709955]
    translation_m: [-0.14055228151333188, -0.11560716355932654, 0.8767995945412741]
  - rotation_vector_rad: [0.058930356716205064, 0.53046734507743332, 0.23920586390642795]
    translation_m: [0.056665143136700791, -0.17913783752552548, 0.89031777085518105]
  - rotation_vector_rad: [0.49860859152094289, 0.35492642636000438, -0.019618284868407641]
    translation_m: [-0.3064599911560707, 0.029596264164974739, 0.87578890849657975]
  - rotation_vector_rad: [-0.54454636125069067, 0.087047262161170522, 0.28060064700713361]
    translation_m: [0.036384638949951476, -0.082909516992432986, 0.99799583297600503]
  - rotation_vector_rad: [0.57069620047028335, 0.069033415527108358, 0.2814525183303927]
    translation_m: [0.37106167316065786, -0.028218695780448444, 0.78805008213301697]
  - rotation_vector_rad: [-0.59923121205176155, 0.33686944713488975, -0.24730052698713695]
    translation_m: [-0.68473645012038731, -0.19339381013353063, 0.97245949877944904]
  - rotation_vector_rad: [0.355275135962552, -0.47432661931447645, 0.0051112120315814731]
    translation_m: [-0.55727541330726693, 0.10197893496489985, 0.87445504189385437]
  - rotation_vector_rad: [0.42171747082195937, 0.090657649396211973, 0.25706325769561356]
    translation_m: [0.11742977074915639, -0.38858020187042386, 1.036555038766692]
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
    - {name: plaster, range_bias_m: 0, lidar_dark: false}
    - {name: wallpaper, range_bias_m: 0, lidar_dark: false}
    - {name: floor_tiles, range_bias_m: 0, lidar_dark: false}
    - {name: ceiling, range_bias_m: 0, lidar_dark: false}
    - {name: table_wood, range_bias_m: 0, lidar_dark: false}
    - {name: cardboard, range_bias_m: 0, lidar_dark: false}
    - {name: black_plastic, range_bias_m: 0.0080000000000000002, lidar_dark: false}
    - {name: red_tin, range_bias_m: 0, lidar_dark: false}
    - {name: ball_orange, range_bias_m: 0, lidar_dark: false}
    - {name: ball_white, range_bias_m: 0, lidar_dark: false}
lidar_sweep:
  start_counts: -1024
  end_counts: 1024
  step_counts: 2
  scans_per_stop: 1
  continuous: false
reference_cloud:
  noise_sigma_m: 0.001
  noise_truncation_sigmas: 4
  max_spacing_m: 0.002
ball_distances:
  sigma_m: 0.001
images:
  board_noise_sigma: 2
  scene_noise_sigma: 1.5
