format: mmcal-dataset
format_version: 1
synthetic: true
seed: 1
sources:
  scene_file: /work/wt-fuzz/configs/scenes/test_small.yaml
  scene_hash: fnv1a64:80240ccefa8904a4
  rig_file: /work/wt-fuzz/configs/rig_paper.yaml
  rig_hash: fnv1a64:b407f4beb2a8a2b8
contents:
  board_pairs: 2
  reference_cloud: true
  truth: true
