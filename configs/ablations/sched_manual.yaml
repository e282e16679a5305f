# Ablation (paper Table 5): "manually specified" query timestamps (fixed by index).
train:
  scheduling: manual
