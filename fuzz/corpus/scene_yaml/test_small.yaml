# A tiny scene for tests: one room corner (two walls and the floor, 2 x 2 m)
# with three ping-pong balls touching its surfaces and two explicit board
# poses. Format: docs/dataset-format.md, "Scene file".
version: 1

materials:
  - name: wall
    texture: noise
    rgb: [0.85, 0.83, 0.78]
    rgb2: [0.45, 0.43, 0.38]
    texture_scale_m: 0.05
  - name: floor
    texture: checker
    rgb: [0.6, 0.6, 0.6]
    rgb2: [0.4, 0.4, 0.4]
    texture_scale_m: 0.25
  - name: ball
    rgb: [1.0, 0.45, 0.05]

rectangles:
  - centre_m: [1.0, 1.0, 0.0]      # floor, facing +z
    u_axis: [1, 0, 0]
    v_axis: [0, 1, 0]
    half_u_m: 1.0
    half_v_m: 1.0
    material: floor
  - centre_m: [2.0, 1.0, 1.0]      # wall x = 2, facing -x
    u_axis: [0, 0, 1]
    v_axis: [0, 1, 0]
    half_u_m: 1.0
    half_v_m: 1.0
    material: wall
  - centre_m: [1.0, 2.0, 1.0]      # wall y = 2, facing -y
    u_axis: [1, 0, 0]
    v_axis: [0, 0, 1]
    half_u_m: 1.0
    half_v_m: 1.0
    material: wall

spheres:
  - centre_m: [1.98, 1.60, 1.20]
    radius_m: 0.02
    material: ball
  - centre_m: [1.55, 1.98, 0.90]
    radius_m: 0.02
    material: ball
  - centre_m: [1.70, 1.70, 0.02]
    radius_m: 0.02
    material: ball

rig:
  world_from_cloud:
    yaw_deg: 45
    translation_m: [0.80, 0.80, 1.00]

boards:
  target: ../targets/chessboard_9x6_40mm.yaml
  world_from_board:
    - rotation_vector_rad: [1.2092, -1.2092, 1.2092]
      translation_m: [1.4, 1.1, 1.2]
    - yaw_deg: 30
      translation_m: [1.3, 1.3, 0.9]
