# A design sweep (docs/sensitivity.md, "Design sweeps"): how many balls the
# extrinsic needs. The default lab's 8 balls cut to the first 3..8 (the
# scene file's order), 10 seeds each, every other setting as `mmcal demo`.
#   mmcal sweep --spec configs/sweeps/num_balls.yaml --out out/sweep_balls
kind: design
scene: ../scenes/lab_static.yaml
rig: ../rig_paper.yaml
property: num_balls
values: [3, 4, 5, 6, 7, 8]
seeds: 10
first_seed: 1
scans_per_stop: 4
views: -1
