# Overlay: the paper's formulation instead of the authors' released code (docs/model.md §13).
# Use: --config configs/sparseworld_r50_704x256.yaml --config configs/variants/paper.yaml
model:
  level_weight_pairing: paper
  distance_bias: squared
  tau_constraint: softplus
  scaling_origin: ego
  ego_cross_bias: paper
  ego_query_recurrence: true
  scf_time: frame_time
  velocity_term: false
  extra_plan_step: false
train:
  loss:
    chamfer: squared_l2
