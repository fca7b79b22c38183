# PPO towards 190 mm: configs/ppo.yaml with a step-height range reaching past 190 mm, a constant learning rate and a
# cheaper, denser evaluation on the heights of the 190 mm goal.
#   python -m training.recipes train --config configs/ppo_tall.yaml --out runs/ppo_tall --minutes 13
base: ppo.yaml
env_kwargs:
  # Training heights 150-210 mm: past the 190 mm goal; below 150 mm every speed climbs (nothing to learn there).
  step_height_range: [0.15, 0.21]
# An upper bound: python -m training.recipes train stops the run at its wall-clock budget (then evaluates and saves).
total_timesteps: 200000000
# Constant: with a wall-clock stop, a linear decay over total_timesteps would be arbitrary.
learning_rate: 3.0e-4
eval:
  # One batch of 128 crawlers, every 1M steps: the learning curve (success on 175-195 mm at the paper's friction).
  n_envs: 128
  n_eval_episodes: 128
  eval_freq: 1000000
  env_kwargs:
    step_height_range: [0.175, 0.195]
    step_mu_d_range: [1.2, 1.2]
    ground_mu_d_range: [0.5, 0.5]
checkpoint:
  save_freq: 1000000
progress_bar: false
