# Smoke test of SAC (tests/test_training.py): a few hundred steps, a tiny net, training starts after 256 steps.
algo: SAC
env_id: CrawlerStep-v0
env_kwargs:
  step_height_range: [0.14, 0.19]
n_envs: 4
seed: 0
total_timesteps: 512
policy: MlpPolicy
policy_kwargs:
  net_arch: [32, 32]
buffer_size: 2000
learning_starts: 256
batch_size: 64
train_freq: 1
gradient_steps: 1
gamma: 0.99
eval:
  n_envs: 4
  n_eval_episodes: 4
  eval_freq: 100000  # never during the run: the end-of-run evaluation is the one checked
  env_kwargs:
    step_mu_d_range: [1.2, 1.2]
    ground_mu_d_range: [0.5, 0.5]
checkpoint:
  save_freq: 256
  save_replay_buffer: true
progress_bar: false
verbose: 0
