# SparseWorld main model (paper Table 1/2; the authors' sparseworld-traj-finetune.py).
# Every value equals the schema default; it is spelled out here so the file documents the model.
work_dir: work_dirs/sparseworld_r50_704x256
seed: 17
model:
  embed_dims: 256
  num_query: 720
  num_fu_query: [60, 60, 60, 60, 40, 40]
  num_frames: 5
  num_views: 6
  num_levels: 4
  num_groups: 4
  num_points: 4
  num_layers: 6
  num_refines: [1, 4, 16, 24, 32, 48]
  backbone:
    depth: 50
    frozen_stages: 1
    norm_eval: true
    with_cp: true
data:
  dataroot: data/nuscenes
  version: v1.0-trainval
  input_size: [256, 704]
train:
  epochs: 64
  finetune_epoch: 5
  batch_size: 2
  lr: 2.0e-4
  weight_decay: 0.01
  grad_clip: 5.0
