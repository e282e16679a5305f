# Ablation (paper Table 5): "no temporal difference" -- every query supervised by every frame.
train:
  scheduling: none
