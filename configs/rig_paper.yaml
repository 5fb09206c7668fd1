# The true rig of the paper (docs/method.md, Table 1), the sensors the
# synthetic lab is rendered and scanned with and the truth calibrations are
# scored against, with the camera of a real capture: lens blur, defocus,
# photon and read noise, vignetting, a tone curve, JPEG, and a board that
# sags, flexes between views and is printed with a local position error.
# The default of `mmcal simulate` and `mmcal demo`. Its board images give a
# stereo RMS of about 0.14 px per point, as real photographs do (OpenCV's
# samples 0.159 px); docs/dataset-format.md, "A lab as hard as a real
# capture". configs/rig_paper_clean.yaml is the same rig with the clean
# camera (the renderer's exactness tests). Format and frames:
# docs/dataset-format.md, "Rig file". Units: metres, radians, pixels.
version: 1

# MYNT EYE D1000-50/Color, 1280 x 720. The paper's own k1 = -0.4739,
# k2 = 0.0894 fold back inside the image (docs/method.md), so both cameras
# carry the monotonic lens given there; the values are those of
# PaperStereoRig() (datasets/synthetic_boards.h). The right camera has the
# paper's focal lengths and, as the paper gives none, the left's principal
# point.
stereo:
  left:
    image_width: 1280
    image_height: 720
    fx: 755.7
    fy: 749.4
    cx: 671.3
    cy: 279.4
    distortion: [-0.25, 0.05, 0.0008, -0.0011, 0.0]  # [k1, k2, p1, p2, k3]
  right:
    image_width: 1280
    image_height: 720
    fx: 737.0797
    fy: 738.1565
    cx: 671.3
    cy: 279.4
    distortion: [-0.25, 0.05, 0.0008, -0.0011, 0.0]
  # p_in_right = right_from_left * p_in_left: the paper's omega, phi, kappa
  # (rad) and X, Y, Z (-119.936, -0.3041, -0.821 mm): the right camera sits
  # 120 mm to the left camera's +x.
  right_from_left:
    rotation_vector_rad: [0.0079, 0.0276, -0.0196]
    translation_m: [-0.119936, -0.0003041, -0.000821]

# Hokuyo URG-04LX-UG01: 683 beams 360/1024 deg apart (0.3515625 deg), centred
# on the scanner's x axis (beam 341 at alpha = 0, so the field is
# +-119.88 deg), 100 ms a mirror turn, 20-5600 mm.
lidar:
  angle_min_rad: -2.0923497946760147   # -341 * 2 pi / 1024
  angle_increment_rad: 0.006135923151542565  # 2 pi / 1024
  num_beams: 683
  range_min_m: 0.02
  range_max_m: 5.6
  scan_time_s: 0.1

# DYNAMIXEL MX-28T: 12-bit encoder (0.088 deg a count). The servo frame is
# the cloud frame; its rotation axis is y.
servo:
  counts_per_turn: 4096
  # p_in_servo = servo_from_lidar * p_in_lidar at servo angle 0. The paper
  # assumes identity (scanner centre on the axis); the true mount is 12.0 mm
  # off the axis (9.5 mm along x, -7.3 mm along z) and tilted by 0.8 deg
  # about x and -1.2 deg about z. The two gauge components that no cloud can
  # show (rotation about the axis y = the encoder zero, translation along y)
  # are zero, so an estimate that fixes them at zero compares directly.
  servo_from_lidar:
    rotation_vector_rad: [0.013962634015954637, 0.0, -0.020943951023931952]
    translation_m: [0.0095, 0.0, -0.0073]

# p_in_left = left_from_cloud * p_in_cloud (the paper's R_PL, T_PL). The
# cloud frame is placed x forward, y left, z up (configs/scenes/*.yaml put
# the servo axis y horizontal, pointing left). The left camera looks
# along the scanner's servo-0 forward direction (cloud +x): nominally
# left x = -cloud y, left y = -cloud z, left z = cloud x, i.e. the rows
# [[0, -1, 0], [0, 0, -1], [1, 0, 0]], here turned by a mounting error of
# rotation vector (0.004, -0.006, 0.003) rad in the left frame. The left
# camera's centre is 30 mm forward of, 60 mm to the left of and 100 mm above
# the cloud origin, so the stereo pair straddles the servo: cloud
# (0.03, 0.06, 0.10); translation_m = -R * that.
left_from_cloud:
  rotation_matrix:
    - [-0.005993939031, -0.999977500114, 0.003011969439]
    - [-0.004008959288, -0.002987969561, -0.999987500064]
    - [0.999974000132, -0.006005938970, -0.003990959379]
  translation_m: [0.059877271234, 0.100298296959, -0.029239767728]

# What both cameras do between the lens and the file (datasets/camera_realism.h;
# the values and their sources: docs/dataset-format.md, "Camera realism").
camera_realism:
  lens_blur: {sigma_centre_px: 0.7, sigma_corner_px: 1.2}  # assumed
  # D1000-50 datasheet: 3.75 um pixels; f/2.0 and the focus assumed.
  defocus: {enabled: true, focus_distance_m: 1.5, f_number: 2.0,
            pixel_pitch_um: 3.75}
  # Full well from the AR0132AT's SNRmax (3.75 um pixels); 4x analog gain.
  sensor: {model: photon, full_well_e: 24500, gain_dn_per_e: 0.0416,
           read_noise_e: 5}
  vignetting: {model: polynomial, coefficients: [-0.3]}  # 0.7 in the corners
  tone: {gamma: 2.2}   # sRGB-like encoding of the YUYV stream
  jpeg: {quality: 90}  # the D1000's MJPG output
# The print (docs/dataset-format.md, "Camera realism"): mrcal's board
# deformation, 1.5 mm of sag at the centre, printed 0.1 % large (assumed);
# a hand-held board's flex of 0.6 mm a view and a print jitter of 0.05 mm,
# set so that the parts of the lab's corner residuals common to a view and
# to a corner id have the size of OpenCV's sample photographs'
# (docs/stereo-calibration.md, "Residuals of real photographs").
board_print: {warp_x_m: 0.00075, warp_y_m: 0.00075, scale_error: 0.001,
              flex_sigma_m: 0.0006, position_jitter_m: 0.00005}
