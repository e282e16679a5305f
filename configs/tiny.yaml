# A model that trains on two CPU cores in minutes on the synthetic world (`sparseworld synth`).
# Same architecture as the paper model, scaled down: ResNet-18, 64-d queries, few queries and points.
_base_: sparseworld_r50_704x256.yaml
work_dir: work_dirs/tiny
model:
  embed_dims: 64
  num_query: 640              # current-frame queries x 32 points = 20,480 points: with perfect points they reach 77.0 %
                              # IoU of a frame, 320 queries 40.6 % (`sparseworld ceiling`; docs/training.md, "The
                              # ceiling of a config"); the evaluator keeps a point only within 3 m of its query's
                              # centroid, so more queries cover more than more points per query
  num_fu_query: [16, 16, 16, 16, 8, 8]
  num_frames: 3
  num_groups: 2
  num_points: 2
  num_layers: 3
  num_refines: [1, 8, 32]
  num_heads: 4
  ffn_dims: 128
  mixing_out_points: 8
  ego_state_scale: 0.1        # the 21-D ego state (m, m/s; norm ~14 here) scaled to 1/10 before MLP_plan: unscaled, the
                              # ego feature that SCF adds to every scene query at every step is as large as the query
                              # features; scaled, the forecast average is better on every seed tried (mIoU avg 1.84 vs
                              # 1.46 over 3 seeds), planning L2 worse (docs/training.md, "Forecast sweep"); the paper
                              # config keeps the reference's 1.0
  backbone:
    depth: 18
    fpn_channels: 64
    with_cp: false
    frozen_stages: -1         # trained whole, BatchNorm in training mode: there are no pretrained weights here. The
    norm_eval: false          # reference's frozen stem + frozen BatchNorm statistics are for an ImageNet ResNet; on a
                              # random init they left the network un-normalised, its FPN features grew to ~1e5 and the
                              # trained model ignored its cameras (docs/training.md, "The backbone from scratch")
data:
  dataroot: data/synth
  version: v1.0-synth
  source_size: [198, 352]
  input_size: [96, 256]
  augment:
    resize_lim: [0.70, 0.76]  # around this size's test scale 0.727 (352 x 198 -> 256 x 96): the reference's absolute
                              # range [0.38, 0.55] is for 1600 x 900 and left up to 59 % of the input zero-filled
                              # here, at a scale the network is never evaluated at (docs/training.md, "Image scale")
    photometric: false        # the reference's jitter (channel swap p = 0.5, hue, saturation) is for real photographs;
                              # in the synthetic world colour is what tells the classes apart, and the jitter hid it:
                              # without it the current frame and the forecast average are better on both seeds tried
                              # (docs/training.md, "A pretrained backbone")
  num_workers: 2
train:
  epochs: 14
  finetune_epoch: 5           # 180 pretraining steps, then 324 finetuning steps: forecast steps K = 1 .. 5 for 36 steps
                              # each, K = 6 (3 s) for the last 144 (with 10 x 50 and finetuning from epoch 4, the 3 s step
                              # trained for 50 steps; the forecast mIoU at 3 s was 4.80 instead of 6.68 on seed 17;
                              # docs/training.md, "The forecast curriculum at 36 steps an epoch")
  batch_size: 1
  lr: 1.0e-3
  warmup_iters: 50
  max_iters_per_epoch: 36     # keeps the demo within minutes on 2 cores (504 steps); 0 = whole epochs
  lr_mult: [cls_branch=5]     # every classifier (the decoder layers' and the forecast head's) at 5x the rate: they start
                              # from the 0.01 prior (bias -4.6) and AdamW moves a weight by about lr a step, so at 1e-3
                              # the demo's 500 steps ended with the scores hugging the 0.35 threshold
  loss:
    focal_alpha: 0.5          # the reference's 0.25 weighs the negatives 3:1 and holds the scores down; with both
                              # changes the median score of well-placed points is 0.53 instead of 0.38, the 2 s forecast
                              # no longer collapses and mIoU at 0 s is 10.5 % instead of 5.5 % (docs/training.md,
                              # "Recipe changes on the pretrained base"); the paper config keeps 0.25 and 1x
