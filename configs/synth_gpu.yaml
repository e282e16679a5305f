# The world model on one GPU (docs/training.md, "One GPU"): the demo's recipe (configs/tiny.yaml) with more of
# everything a GPU step affords at almost the same cost, on a larger synthetic world. The step of this model is
# bound by kernel launches, not by arithmetic (docs/performance.md), so wider features, more queries and four
# samples per step cost little more time than the demo's step; what it buys is 19x the samples of the demo.
# One command: scripts/gpu_world_model.sh (world 24 scenes x 40 key frames, backbone pretraining, training,
# evaluation on the 6 held-out scenes); on a CPU the same command runs, hours instead of minutes.
_base_: tiny.yaml
work_dir: work_dirs/synth_gpu
model:
  embed_dims: 128
  num_query: 960              # 960 x 32 points: 89.4 % IoU with perfect points (`sparseworld ceiling`), 640: 77.0 %
  ffn_dims: 256
  backbone:
    fpn_channels: 128
    channels_last: true       # no numerical effect (docs/performance.md)
data:
  dataroot: data/synth_gpu
  num_workers: 8
train:
  epochs: 24
  finetune_epoch: 8           # 800 pretraining steps, then 1,600 finetuning steps (forecast steps K = 1 .. 6)
  batch_size: 4
  warmup_iters: 100
  max_iters_per_epoch: 100
  eval_interval: 4            # the learning curve: 48 held-out samples every 4 epochs and after the last
  eval_max_samples: 48
  loss:
    traj_weight: 0.1          # the planning terms at a tenth: at 1.0 they set every clipped update's size (docs/training.md,
                              # "The trajectory terms' weight"); on this world mIoU 0 s 19.3 against 18.2, car 7.3 against
                              # 4.4 %, truck 13.3 against 6.8 %, forecast still above copying ("One GPU")
