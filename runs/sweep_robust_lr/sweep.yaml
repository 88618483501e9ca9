# Does the robust preset learn from its first step with the learning rate it switches to at
# 7.5 M? Both of its runs stalled until that switch (docs/training.md). Two trials, one per
# core here, each judged on 3d-obstacles in its own (realistic) world at every checkpoint.
#   quad_train sweep sweeps/robust_learning_rate.yaml --out runs/sweep_robust_lr
preset: robust
space:
  ppo.learning_rate: [0.0001]
  seed: [0, 1]
metric: {name: success_rate, scenarios: [3d-obstacles], episodes: 30}
