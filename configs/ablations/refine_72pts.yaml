# Variant: the -72pts refine schedule of the reference (gradient accumulation over 2 iterations).
model:
  num_refines: [1, 4, 16, 36, 48, 72]
train:
  grad_accum: 2
