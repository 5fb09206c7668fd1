# A design sweep (docs/sensitivity.md, "Design sweeps"): the ball layout
# spread from half to 1.5 times its size in each wall's plane (lab_static's
# east balls sit near the corner: about 1.6 moves one off its wall), 5
# seeds each.
#   mmcal sweep --spec configs/sweeps/ball_spread.yaml --out out/sweep_spread
kind: design
scene: ../scenes/lab_static.yaml
rig: ../rig_paper.yaml
property: ball_spread_scale
values: [0.5, 0.75, 1, 1.25, 1.5]
seeds: 5
