# TQC (sb3-contrib) on the configs/ppo_tall.yaml task: the off-policy learner of the equal-wall-clock comparison.
# RL Zoo-style continuous-control settings with the batched env.
#   python -m training.recipes train --config configs/tqc_tall.yaml --out runs/tqc_tall --minutes 13
algo: TQC
env_id: CrawlerStep-v0
# configs/ppo_tall.yaml's task (written out: this config has no base).
env_kwargs:
  step_height_range: [0.15, 0.21]
  step_mu_d_range: [1.0, 1.4]
  ground_mu_d_range: [0.4, 0.6]
  start_gap_range: [0.10, 0.35]
max_episode_steps: 1000
# 32 crawlers a vector step: the update, not the physics, is the cost, so a small batch suffices.
n_envs: 32
seed: 0
total_timesteps: 200000000  # an upper bound: the wall-clock budget stops the run
policy: MlpPolicy
policy_kwargs:
  net_arch: [256, 256]
  n_critics: 2
  n_quantiles: 25
top_quantiles_to_drop_per_net: 2
buffer_size: 1000000
learning_starts: 10000
batch_size: 256
# 4 gradient steps per vector step of 32 crawlers: one update per 8 samples.
train_freq: 1
gradient_steps: 4
learning_rate: 3.0e-4
tau: 0.005
gamma: 0.99
ent_coef: auto
normalize:
  norm_obs: true
  norm_reward: false
  clip_obs: 10.0
eval:
  n_envs: 128
  n_eval_episodes: 128
  eval_freq: 250000  # off-policy runs make fewer steps in the budget: a denser learning curve than PPO's
  deterministic: true
  env_kwargs:
    step_height_range: [0.175, 0.195]
    step_mu_d_range: [1.2, 1.2]
    ground_mu_d_range: [0.5, 0.5]
checkpoint:
  save_freq: 250000
progress_bar: false
device: cpu
torch_threads: 1
verbose: 1
