# Ablation (paper Table 3): without Adaptive Scaling (gamma = 1).
model:
  adaptive_scaling: false
