# A design sweep (docs/sensitivity.md, "Design sweeps"): the balls' radius
# from 15 to 40 mm (the paper's ping-pong balls are 20 mm), each ball still
# touching the wall it rests on, 5 seeds each.
#   mmcal sweep --spec configs/sweeps/ball_radius.yaml --out out/sweep_radius
kind: design
scene: ../scenes/lab_static.yaml
rig: ../rig_paper.yaml
property: ball_radius_m
values: [0.015, 0.02, 0.025, 0.03, 0.04]
seeds: 5
