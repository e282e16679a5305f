# Ablation (paper Table 3): without the 4-D position encoding in forecasting.
model:
  pe_4d: false
