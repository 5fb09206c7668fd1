# A design sweep (docs/sensitivity.md, "What the offset model buys"): the
# true lidar-to-axis mount scaled from 0 (the scanner on the servo axis, the
# paper's eq. 2 exactly true) to 1.5 times the rig file's (12.0 mm off the
# axis, tilted 0.8 deg about x and -1.2 deg about z), 5 seeds each; every
# run calibrated with the offset model (mmcal) and without it (the eq. 2
# cloud, the same extrinsic solver and colouring), and both clouds'
# RMSE against the reference and wrong-colour share recorded.
#   mmcal sweep --spec configs/sweeps/offset_model.yaml --out out/sweep_offset_model
kind: design
scene: ../scenes/lab_static.yaml
rig: ../rig_paper.yaml
property: axis_mount_scale
values: [0, 0.25, 0.5, 1, 1.5]
seeds: 5
compare_offset_model: true
