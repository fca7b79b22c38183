# SAC on the configs/ppo_tall.yaml task: the equal-wall-clock comparison (docs/results/comparison.md), with TQC's
# off-policy settings (configs/tqc_tall.yaml) minus the quantile critics.
#   python -m training.recipes train --config configs/sac_tall.yaml --out runs/sac_tall --minutes 13
base: sac.yaml
env_kwargs:
  step_height_range: [0.15, 0.21]
total_timesteps: 200000000  # an upper bound: the wall-clock budget stops the run
# configs/tqc_tall.yaml's update-to-data ratio and discount.
gradient_steps: 4
gamma: 0.99
eval:
  # configs/tqc_tall.yaml's evaluation.
  n_envs: 128
  n_eval_episodes: 128
  eval_freq: 250000
  env_kwargs:
    step_height_range: [0.175, 0.195]
    step_mu_d_range: [1.2, 1.2]
    ground_mu_d_range: [0.5, 0.5]
checkpoint:
  save_freq: 250000
progress_bar: false
