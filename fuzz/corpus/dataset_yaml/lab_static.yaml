format: mmcal-dataset
format_version: 1
synthetic: true
seed: 1
sources:
  scene_file: /work/wt-fuzz/configs/scenes/lab_static.yaml
  scene_hash: fnv1a64:485d15655ca36177
  rig_file: /work/wt-fuzz/configs/rig_paper.yaml
  rig_hash: fnv1a64:b407f4beb2a8a2b8
contents:
  board_pairs: 12
  reference_cloud: false
  truth: true
