algo: PPO
env_id: CrawlerStairs-v0
env_kwargs:
  curriculum: false
  rise_range:
  - 0.15
  - 0.2
  run_range:
  - 0.25
  - 0.45
  n_steps_range:
  - 3
  - 5
max_episode_steps: 2000
n_envs: 64
seed: 0
total_timesteps: 50000000
policy: MlpPolicy
policy_kwargs:
  net_arch:
    pi:
    - 64
    - 64
    vf:
    - 64
    - 64
  activation_fn: tanh
frame_stack: null
warm_start_log_std: null
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
eval:
  n_envs: 64
  n_eval_episodes: 128
  eval_freq: 2000000
  deterministic: true
  seed: null
  env_kwargs:
    curriculum: false
    rise_range:
    - 0.17
    - 0.18
checkpoint:
  save_freq: 2000000
  save_replay_buffer: false
progress_bar: false
device: cpu
torch_threads: 1
numba_threads: 1
verbose: 1
n_steps: 256
batch_size: 4096
n_epochs: 5
gamma: 0.998
gae_lambda: 0.95
learning_rate: lin_3.0e-4
clip_range: 0.2
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
