# Smoke test of the training pipeline (tests/test_training.py): a few thousand steps, tiny batches.
algo: PPO
env_id: CrawlerStep-v0
env_kwargs:
  step_height_range: [0.14, 0.19]
n_envs: 8
seed: 0
total_timesteps: 2048
policy: MlpPolicy
policy_kwargs:
  net_arch: [32, 32]
  activation_fn: tanh
n_steps: 128
batch_size: 256
n_epochs: 2
gamma: 0.99
learning_rate: 3.0e-4
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
eval:
  n_envs: 8
  n_eval_episodes: 8
  eval_freq: 1024
  deterministic: true
  env_kwargs:
    step_mu_d_range: [1.2, 1.2]
    ground_mu_d_range: [0.5, 0.5]
checkpoint:
  save_freq: 1024
progress_bar: false
verbose: 0
