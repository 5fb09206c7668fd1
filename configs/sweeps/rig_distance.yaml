# A design sweep (docs/sensitivity.md, "Design sweeps"): the rig moved back
# from the room's corner along the left camera's optical axis (metres from
# the default lab's position; the room's walls limit it), 5 seeds each.
#   mmcal sweep --spec configs/sweeps/rig_distance.yaml --out out/sweep_distance
kind: design
scene: ../scenes/lab_static.yaml
rig: ../rig_paper.yaml
property: rig_distance_m
values: [-0.5, -0.25, 0, 0.25, 0.5]
seeds: 5
