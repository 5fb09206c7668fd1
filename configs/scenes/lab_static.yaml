# The default synthetic scene: the paper's lab in static mode. A room of
# 4 x 3 x 2.7 m (world x in [0, 4], y in [0, 3], z in [0, 2.7], z up) with
# textured walls; its north-east corner (x = 4, y = 3) carries 8 ping-pong
# balls (radius 20 mm), four on each of its two walls, 1.5 to 1.9 m from
# the rig; a table with two boxes and a tin stands in front of the east wall,
# so the lidar and the camera 10 cm above it see different parts of the
# wall behind them (occlusion). The board poses for the stereo calibration
# come from the generator below. Format: docs/dataset-format.md,
# "Scene file". Units: metres; rectangles face into the room (normal
# u_axis x v_axis).
version: 1

materials:
  - name: plaster            # the corner walls: fine noise so stereo has texture
    texture: noise
    rgb: [0.88, 0.86, 0.80]
    rgb2: [0.50, 0.47, 0.41]
    texture_scale_m: 0.03
  - name: wallpaper          # the other two walls
    texture: checker
    rgb: [0.85, 0.84, 0.80]
    rgb2: [0.35, 0.40, 0.45]
    texture_scale_m: 0.12
  - name: floor_tiles
    texture: checker
    rgb: [0.62, 0.57, 0.50]
    rgb2: [0.42, 0.38, 0.33]
    texture_scale_m: 0.30
  - name: ceiling
    texture: noise
    rgb: [0.93, 0.93, 0.92]
    rgb2: [0.80, 0.80, 0.78]
    texture_scale_m: 0.10
  - name: table_wood
    texture: noise
    rgb: [0.58, 0.40, 0.22]
    rgb2: [0.34, 0.21, 0.11]
    texture_scale_m: 0.02
  - name: cardboard
    texture: noise
    rgb: [0.72, 0.56, 0.36]
    rgb2: [0.55, 0.41, 0.25]
    texture_scale_m: 0.015
  - name: black_plastic      # dark: the URG reads it a little long
    texture: solid
    rgb: [0.06, 0.06, 0.07]
    range_bias_m: 0.008
  - name: red_tin
    texture: solid
    rgb: [0.75, 0.10, 0.08]
  - name: ball_orange
    texture: solid
    rgb: [1.00, 0.45, 0.05]
  - name: ball_white
    texture: solid
    rgb: [0.96, 0.96, 0.94]

rectangles:
  - centre_m: [2.0, 1.5, 0.0]      # floor, facing +z
    u_axis: [1, 0, 0]
    v_axis: [0, 1, 0]
    half_u_m: 2.0
    half_v_m: 1.5
    material: floor_tiles
  - centre_m: [2.0, 1.5, 2.7]      # ceiling, facing -z
    u_axis: [0, 1, 0]
    v_axis: [1, 0, 0]
    half_u_m: 1.5
    half_v_m: 2.0
    material: ceiling
  - centre_m: [4.0, 1.5, 1.35]     # east wall x = 4, facing -x (corner)
    u_axis: [0, 0, 1]
    v_axis: [0, 1, 0]
    half_u_m: 1.35
    half_v_m: 1.5
    material: plaster
  - centre_m: [2.0, 3.0, 1.35]     # north wall y = 3, facing -y (corner)
    u_axis: [1, 0, 0]
    v_axis: [0, 0, 1]
    half_u_m: 2.0
    half_v_m: 1.35
    material: plaster
  - centre_m: [0.0, 1.5, 1.35]     # west wall x = 0, facing +x
    u_axis: [0, 1, 0]
    v_axis: [0, 0, 1]
    half_u_m: 1.5
    half_v_m: 1.35
    material: wallpaper
  - centre_m: [2.0, 0.0, 1.35]     # south wall y = 0, facing +y
    u_axis: [0, 0, 1]
    v_axis: [1, 0, 0]
    half_u_m: 1.35
    half_v_m: 2.0
    material: wallpaper

boxes:
  # The table, 0.70 x 0.60 m, top at 0.75 m, 10 cm in front of the east wall.
  - centre_m: [3.55, 1.95, 0.73]   # top board
    half_extents_m: [0.35, 0.30, 0.02]
    material: table_wood
  - centre_m: [3.23, 1.68, 0.355]  # legs
    half_extents_m: [0.02, 0.02, 0.355]
    material: table_wood
  - centre_m: [3.87, 1.68, 0.355]
    half_extents_m: [0.02, 0.02, 0.355]
    material: table_wood
  - centre_m: [3.23, 2.22, 0.355]
    half_extents_m: [0.02, 0.02, 0.355]
    material: table_wood
  - centre_m: [3.87, 2.22, 0.355]
    half_extents_m: [0.02, 0.02, 0.355]
    material: table_wood
  # On the table.
  - centre_m: [3.42, 1.84, 0.85]   # a carton, turned 20 deg
    yaw_deg: 20
    half_extents_m: [0.10, 0.08, 0.10]
    material: cardboard
  - centre_m: [3.76, 2.08, 0.82]   # a black case
    half_extents_m: [0.08, 0.12, 0.07]
    material: black_plastic

cylinders:
  - base_m: [3.40, 2.12, 0.75]     # a tin on the table
    axis: [0, 0, 1]
    radius_m: 0.05
    height_m: 0.22
    material: red_tin

# Ping-pong balls, radius 20 mm, each touching its wall: the centre one
# radius (0.02 m) off the wall surface (x = 3.98 or y = 2.98). Their heights
# and spacings differ so that no two inter-ball distances are alike. (A ball
# on the floor near the corner would lie below the cameras' view.)
spheres:
  - centre_m: [3.98, 2.30, 1.45]   # east wall
    radius_m: 0.02
    material: ball_orange
  - centre_m: [3.98, 2.55, 0.98]
    radius_m: 0.02
    material: ball_white
  - centre_m: [3.98, 2.82, 1.32]
    radius_m: 0.02
    material: ball_orange
  - centre_m: [3.98, 2.65, 1.62]
    radius_m: 0.02
    material: ball_white
  - centre_m: [3.78, 2.98, 1.55]   # north wall
    radius_m: 0.02
    material: ball_white
  - centre_m: [3.48, 2.98, 1.05]
    radius_m: 0.02
    material: ball_orange
  - centre_m: [3.22, 2.98, 1.38]
    radius_m: 0.02
    material: ball_white
  - centre_m: [3.62, 2.98, 0.72]
    radius_m: 0.02
    material: ball_orange

# The rig: the cloud (= servo) frame x forward, y left, z up (servo axis
# horizontal), its origin 1.05 m above the floor, turned 45 deg to face the
# corner. The cameras sit 10 cm higher (configs/rig_paper.yaml).
rig:
  world_from_cloud:
    yaw_deg: 45
    translation_m: [2.60, 1.60, 1.05]

# The chessboard shown to the stereo pair, in 30 seeded poses a person would
# hold 0.6 to 2.0 m in front of the left camera (nearer where the room is in
# the way), whole in both images, inside the room (datasets/board_poses.h).
boards:
  target: ../targets/chessboard_9x6_40mm.yaml
  generator:
    count: 30
    distance_m: [0.6, 2.0]
    max_tilt_deg: 40
    max_roll_deg: 20
    seed: 2024
