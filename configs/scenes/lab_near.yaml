# A small synthetic lab: a room of 3 x 2.5 x 2.5 m (world x in [0, 3], y in
# [0, 2.5], z in [0, 2.5], z up). 10 ping-pong balls (radius 20 mm) lie on
# all three surfaces of its north-east corner: four on the east wall, three
# on the north wall and three on the floor, 1.1 to 1.6 m from the rig, which
# stands low (0.45 m) so that the floor in front of the corner is in the
# cameras' view; the lidar meets the wall balls at 8-46 deg incidence and
# the floor balls at 69-71 deg. A bin stands by the north wall, out of the
# cameras' view. There is no box: a crate of 0.4 x 0.5 x 0.4 m on the floor
# 0.5-1 m from the rig biased the axis calibration (calibrate-axis, one
# scan a stop) by 0.3-1.7 mm, 6-21 of its sigmas. Beside
# configs/scenes/lab_static.yaml it differs in the room, the rig's height,
# the surfaces carrying the balls, their count and their distances. Format:
# docs/dataset-format.md, "Scene file". Units: metres; rectangles face into
# the room (normal u_axis x v_axis).
version: 1

materials:
  - name: plaster            # the corner walls: fine noise so stereo has texture
    texture: noise
    rgb: [0.88, 0.86, 0.80]
    rgb2: [0.50, 0.47, 0.41]
    texture_scale_m: 0.025
  - name: wallpaper          # the other two walls
    texture: checker
    rgb: [0.85, 0.84, 0.80]
    rgb2: [0.35, 0.40, 0.45]
    texture_scale_m: 0.10
  - name: linoleum           # the floor: noise, textured for stereo
    texture: noise
    rgb: [0.62, 0.58, 0.52]
    rgb2: [0.40, 0.36, 0.31]
    texture_scale_m: 0.025
  - name: ceiling
    texture: noise
    rgb: [0.93, 0.93, 0.92]
    rgb2: [0.80, 0.80, 0.78]
    texture_scale_m: 0.10
  - name: grey_plastic
    texture: solid
    rgb: [0.30, 0.31, 0.33]
  - name: ball_orange
    texture: solid
    rgb: [1.00, 0.45, 0.05]
  - name: ball_white
    texture: solid
    rgb: [0.96, 0.96, 0.94]

rectangles:
  - centre_m: [1.5, 1.25, 0.0]     # floor, facing +z (corner)
    u_axis: [1, 0, 0]
    v_axis: [0, 1, 0]
    half_u_m: 1.5
    half_v_m: 1.25
    material: linoleum
  - centre_m: [1.5, 1.25, 2.5]     # ceiling, facing -z
    u_axis: [0, 1, 0]
    v_axis: [1, 0, 0]
    half_u_m: 1.25
    half_v_m: 1.5
    material: ceiling
  - centre_m: [3.0, 1.25, 1.25]    # east wall x = 3, facing -x (corner)
    u_axis: [0, 0, 1]
    v_axis: [0, 1, 0]
    half_u_m: 1.25
    half_v_m: 1.25
    material: plaster
  - centre_m: [1.5, 2.5, 1.25]     # north wall y = 2.5, facing -y (corner)
    u_axis: [1, 0, 0]
    v_axis: [0, 0, 1]
    half_u_m: 1.5
    half_v_m: 1.25
    material: plaster
  - centre_m: [0.0, 1.25, 1.25]    # west wall x = 0, facing +x
    u_axis: [0, 1, 0]
    v_axis: [0, 0, 1]
    half_u_m: 1.25
    half_v_m: 1.25
    material: wallpaper
  - centre_m: [1.5, 0.0, 1.25]     # south wall y = 0, facing +y
    u_axis: [0, 0, 1]
    v_axis: [1, 0, 0]
    half_u_m: 1.25
    half_v_m: 1.5
    material: wallpaper

cylinders:
  - base_m: [1.20, 2.30, 0.0]      # a bin by the north wall
    axis: [0, 0, 1]
    radius_m: 0.15
    height_m: 0.40
    material: grey_plastic

# Ping-pong balls, radius 20 mm, each touching its surface: four on the
# east wall (centre x = 2.98), three on the north wall (centre y = 2.48),
# three on the floor (centre z = 0.02), all at least 0.2 m from the edges
# where two surfaces meet. No two inter-ball distances are alike (2.5 mm
# apart at least).
spheres:
  - centre_m: [2.98, 1.46, 0.57]   # east wall
    radius_m: 0.02
    material: ball_orange
  - centre_m: [2.98, 1.74, 0.33]
    radius_m: 0.02
    material: ball_white
  - centre_m: [2.98, 2.16, 0.78]
    radius_m: 0.02
    material: ball_orange
  - centre_m: [2.98, 1.66, 0.85]
    radius_m: 0.02
    material: ball_white
  - centre_m: [2.76, 2.48, 0.49]   # north wall
    radius_m: 0.02
    material: ball_white
  - centre_m: [2.37, 2.48, 0.83]
    radius_m: 0.02
    material: ball_orange
  - centre_m: [2.06, 2.48, 0.27]
    radius_m: 0.02
    material: ball_white
  - centre_m: [2.73, 1.93, 0.02]   # floor
    radius_m: 0.02
    material: ball_orange
  - centre_m: [2.54, 2.27, 0.02]
    radius_m: 0.02
    material: ball_white
  - centre_m: [2.23, 2.24, 0.02]
    radius_m: 0.02
    material: ball_orange

# The rig: the cloud (= servo) frame x forward, y left, z up (servo axis
# horizontal), its origin 0.45 m above the floor, turned 50 deg to face the
# corner (the east wall 1.0 m away, the north wall 1.4 m). The cameras sit
# 10 cm higher (configs/rig_paper.yaml).
rig:
  world_from_cloud:
    yaw_deg: 50
    translation_m: [1.95, 1.12, 0.45]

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
    seed: 2026
