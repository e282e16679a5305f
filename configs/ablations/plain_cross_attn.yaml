# Ablation (paper Table 4): common (plain) cross-attention for the ego query instead of spatial.
model:
  spatial_cross_attn: false
