# A wide synthetic lab: a room of 6 x 5 x 3 m (world x in [0, 6], y in
# [0, 5], z in [0, 3], z up). 6 foam balls of radius 40 mm lie on the west
# wall (x = 0) and on the floor in front of it, 2.3 to 2.7 m from the lidar
# (2.3-2.7 m from the left camera). The rig stands 1.45 m high, 2.4 m from
# that wall, pitched 22 deg down so that the cameras see the floor in front
# of the wall; the lidar meets the wall's balls at 9-30 deg incidence and
# the floor's at 53-54 deg. A table with a carton and a tin stands against
# the north wall, right of the balls. Beside configs/scenes/lab_static.yaml
# it differs in the room, the rig's height and pitch (the servo axis
# horizontal, the scan plane's zero pitched down), the surfaces carrying
# the balls, their count, size and distances. Why larger balls: with one
# scan a stop the Hokuyo puts about 15 returns on a 20 mm ball at 2.2 m,
# each with 17 mm of range noise against the ball's 20 mm height, which the
# bump detector (docs/sphere-detection-lidar.md) cannot tell from the
# wall's noise (20 mm balls at 1.6-1.9 m in this room: 2-3 of 6 found; at
# 2.0-2.3 m: 1-3). Format: docs/dataset-format.md, "Scene file". Units:
# metres; rectangles face into the room (normal u_axis x v_axis).
version: 1

materials:
  - name: plaster            # the west wall: fine noise so stereo has texture
    texture: noise
    rgb: [0.88, 0.85, 0.78]
    rgb2: [0.50, 0.46, 0.40]
    texture_scale_m: 0.04
  # The other three walls: saturated enough (S >= 0.2) that the white-ball
  # cue (S <= 0.07, docs/sphere-detection-image.md) takes no light square of
  # the north wall, which is in view.
  - name: wallpaper
    texture: checker
    rgb: [0.82, 0.76, 0.64]
    rgb2: [0.38, 0.42, 0.50]
    texture_scale_m: 0.15
  - name: concrete           # the floor: noise, textured for stereo
    texture: noise
    rgb: [0.60, 0.56, 0.50]
    rgb2: [0.36, 0.33, 0.29]
    texture_scale_m: 0.04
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
  - centre_m: [3.0, 2.5, 0.0]      # floor, facing +z
    u_axis: [1, 0, 0]
    v_axis: [0, 1, 0]
    half_u_m: 3.0
    half_v_m: 2.5
    material: concrete
  - centre_m: [3.0, 2.5, 3.0]      # ceiling, facing -z
    u_axis: [0, 1, 0]
    v_axis: [1, 0, 0]
    half_u_m: 2.5
    half_v_m: 3.0
    material: ceiling
  - centre_m: [0.0, 2.5, 1.5]      # west wall x = 0, facing +x (the balls)
    u_axis: [0, 1, 0]
    v_axis: [0, 0, 1]
    half_u_m: 2.5
    half_v_m: 1.5
    material: plaster
  - centre_m: [3.0, 5.0, 1.5]      # north wall y = 5, facing -y
    u_axis: [1, 0, 0]
    v_axis: [0, 0, 1]
    half_u_m: 3.0
    half_v_m: 1.5
    material: wallpaper
  - centre_m: [6.0, 2.5, 1.5]      # east wall x = 6, facing -x
    u_axis: [0, 0, 1]
    v_axis: [0, 1, 0]
    half_u_m: 1.5
    half_v_m: 2.5
    material: wallpaper
  - centre_m: [3.0, 0.0, 1.5]      # south wall y = 0, facing +y
    u_axis: [0, 0, 1]
    v_axis: [1, 0, 0]
    half_u_m: 1.5
    half_v_m: 3.0
    material: wallpaper

boxes:
  # A table, 1.00 x 0.60 m, top at 0.75 m, 5 cm in front of the north wall.
  - centre_m: [1.20, 4.65, 0.73]   # top board
    half_extents_m: [0.50, 0.30, 0.02]
    material: table_wood
  - centre_m: [0.73, 4.38, 0.355]  # legs
    half_extents_m: [0.02, 0.02, 0.355]
    material: table_wood
  - centre_m: [1.67, 4.38, 0.355]
    half_extents_m: [0.02, 0.02, 0.355]
    material: table_wood
  - centre_m: [0.73, 4.92, 0.355]
    half_extents_m: [0.02, 0.02, 0.355]
    material: table_wood
  - centre_m: [1.67, 4.92, 0.355]
    half_extents_m: [0.02, 0.02, 0.355]
    material: table_wood
  - centre_m: [1.05, 4.62, 0.87]   # a carton on it, turned 15 deg
    yaw_deg: 15
    half_extents_m: [0.15, 0.10, 0.12]
    material: cardboard

cylinders:
  - base_m: [1.45, 4.55, 0.75]     # a tin on the table
    axis: [0, 0, 1]
    radius_m: 0.05
    height_m: 0.22
    material: red_tin

# Foam balls, radius 40 mm (80 mm across, twice a ping-pong ball), each
# touching its surface: three on the west wall (centre x = 0.04) at heights
# 0.65-1.23 m, three on the floor (centre z = 0.04) 0.52-0.96 m from that
# wall. No two inter-ball distances are alike (54 mm apart at least).
spheres:
  - centre_m: [0.04, 2.41, 1.23]   # west wall
    radius_m: 0.04
    material: ball_orange
  - centre_m: [0.04, 2.93, 0.65]
    radius_m: 0.04
    material: ball_white
  - centre_m: [0.04, 3.45, 1.05]
    radius_m: 0.04
    material: ball_white
  - centre_m: [0.52, 2.30, 0.04]   # floor
    radius_m: 0.04
    material: ball_orange
  - centre_m: [0.96, 3.33, 0.04]
    radius_m: 0.04
    material: ball_white
  - centre_m: [0.60, 3.02, 0.04]
    radius_m: 0.04
    material: ball_orange

# The rig: the cloud (= servo) frame x forward, y left, z up before the
# pitch; its origin 1.45 m above the floor and 2.4 m from the west wall,
# turned 150 deg (yaw) to face that wall, then pitched 22 deg down about its
# y axis (the servo axis, which stays horizontal): rotation_vector_rad is
# that of Rz(150 deg) * Ry(22 deg). The cameras sit 10 cm above the origin
# along the cloud's z (configs/rig_paper.yaml).
rig:
  world_from_cloud:
    rotation_vector_rad: [-0.500760188195280, 0.134178288028582, 2.576187837218076]
    translation_m: [2.40, 2.15, 1.45]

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
    seed: 2025
