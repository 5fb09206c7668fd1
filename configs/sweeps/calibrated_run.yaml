# A perturbation sweep of the parameters that move the colours (docs/
# sensitivity.md, "Perturbation sweeps"): the calibrated run of `mmcal demo`
# (out/demo), each parameter moved over +-3 of its 1-sigma, then 200 draws
# of every parameter at once from the calibration files' covariances.
#   mmcal sweep --spec configs/sweeps/calibrated_run.yaml --out out/sweep_run
kind: perturbation
dataset: ../../out/demo/dataset
calibration: ../../out/demo/calib
parameters:
  - {name: extrinsic.rx, range_sigmas: [-3, 3], steps: 13}
  - {name: extrinsic.ry, range_sigmas: [-3, 3], steps: 13}
  - {name: extrinsic.rz, range_sigmas: [-3, 3], steps: 13}
  - {name: extrinsic.tx, range_sigmas: [-3, 3], steps: 13}
  - {name: extrinsic.ty, range_sigmas: [-3, 3], steps: 13}
  - {name: extrinsic.tz, range_sigmas: [-3, 3], steps: 13}
  - {name: stereo.left_fx, range_sigmas: [-3, 3], steps: 13}
  - {name: stereo.left_cx, range_sigmas: [-3, 3], steps: 13}
  - {name: stereo.left_k1, range_sigmas: [-3, 3], steps: 13}
  - {name: stereo.right_from_left_tx, range_sigmas: [-3, 3], steps: 13}
  - {name: axis.tilt_x, range_sigmas: [-3, 3], steps: 13}
  - {name: axis.offset_x, range_sigmas: [-3, 3], steps: 13}
joint_draws: 200
