# Ablation (paper Table 3): without state conditioning of the scene queries.
model:
  state_condition: false
