# RecurrentPPO (sb3-contrib, LSTM 64) on the configs/ppo_tall.yaml task: the equal-wall-clock comparison
# (docs/results/comparison.md), beside PPO, PPO + 4-frame history and TQC (the same --minutes each).
#   python -m training.recipes train --config configs/recurrent_ppo_tall.yaml --out runs/recurrent_ppo_tall --minutes 13
base: recurrent_ppo.yaml
env_kwargs:
  step_height_range: [0.15, 0.21]
total_timesteps: 200000000  # an upper bound: the wall-clock budget stops the run
eval:
  # configs/ppo_tall.yaml's evaluation, at a point per 500k steps (fewer steps fit the budget than PPO's).
  n_envs: 128
  n_eval_episodes: 128
  eval_freq: 500000
  env_kwargs:
    step_height_range: [0.175, 0.195]
    step_mu_d_range: [1.2, 1.2]
    ground_mu_d_range: [0.5, 0.5]
checkpoint:
  save_freq: 500000
progress_bar: false
