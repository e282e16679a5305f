# Ablation (paper Table 4): no ego-state input (the vector is zeroed; the non-dagger setting).
model:
  ego_state_input: zeroed
