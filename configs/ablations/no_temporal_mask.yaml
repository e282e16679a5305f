# Ablation (paper Table 3): without the temporal mask in decoder self-attention.
model:
  temporal_mask: false
