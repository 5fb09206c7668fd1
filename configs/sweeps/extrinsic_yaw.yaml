# A perturbation sweep (docs/sensitivity.md, "Perturbation sweeps"): the
# calibrated run of `mmcal demo` (out/demo) with the extrinsic's yaw (about
# the left camera's y axis) moved over +-1 deg, and the cloud's, the balls'
# and the colours' response.
#   bash scripts/demo.sh
#   mmcal sweep --spec configs/sweeps/extrinsic_yaw.yaml --out out/sweep_yaw
kind: perturbation
dataset: ../../out/demo/dataset
calibration: ../../out/demo/calib
parameters:
  - {name: extrinsic.yaw, range: [-1, 1], steps: 41}
