# A design sweep (docs/sensitivity.md, "Design sweeps"): the cameras'
# photon noise from half to four times the realistic rig's at every grey
# level, 5 seeds each (each value renders its own boards: no stereo shared).
#   mmcal sweep --spec configs/sweeps/image_noise.yaml --out out/sweep_noise
kind: design
scene: ../scenes/lab_static.yaml
rig: ../rig_paper.yaml
property: image_noise_scale
values: [0.5, 1, 2, 4]
seeds: 5
