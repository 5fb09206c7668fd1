# A design sweep (docs/sensitivity.md, "Design sweeps"): the true
# lidar-to-servo-axis offset's length from 0 to 20 mm (its direction as in
# the rig file), 5 seeds each, the axis offset calibrated as always.
#   mmcal sweep --spec configs/sweeps/axis_offset.yaml --out out/sweep_axis
kind: design
scene: ../scenes/lab_static.yaml
rig: ../rig_paper.yaml
property: axis_offset_m
values: [0, 0.005, 0.010, 0.015, 0.020]
seeds: 5
