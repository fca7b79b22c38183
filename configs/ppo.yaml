# PPO on CrawlerStep-v0: the quick recipe, one training run (the three-stage recipe configs/ppo_tall_stage1-3.yaml
# climbs higher); the base of the other PPO configs.
#   python -m training.train --config configs/ppo.yaml --out runs/ppo
algo: PPO
env_id: CrawlerStep-v0
env_kwargs:
  # Weighted towards the hard heights (constant speeds climb ~162-170 mm); lower steps are easy at any speed.
  step_height_range: [0.12, 0.19]
  # The env's defaults, written out: friction around the paper's concrete / tile pairs (mu_s = 1.2 mu_d), start
  # gaps 0.10-0.35 m; the reward weights are the env's too (a lower failure_penalty made policies sloppier).
  step_mu_d_range: [1.0, 1.4]
  ground_mu_d_range: [0.4, 0.6]
  start_gap_range: [0.10, 0.35]
# 20 s episodes in training and its evaluation (a climb takes 3-8 s, so stalls waste fewer steps); the evaluation
# CLI keeps the registered 30 s.
max_episode_steps: 1000
n_envs: 64
seed: 0
# The recipe's fixed length (the linear learning-rate decay below runs over it).
total_timesteps: 45000000
policy: MlpPolicy
policy_kwargs:
  net_arch:
    pi: [64, 64]
    vf: [64, 64]
  activation_fn: tanh
# 64 envs x 256 steps = 16384 samples per update, 4 minibatches x 5 epochs: more updates per sample than 128 envs,
# which learned the surge timing more slowly.
n_steps: 256
batch_size: 4096
n_epochs: 5
# A climb is 150-400 control steps (50 Hz): gamma 0.995 (horizon ~200 steps) lets the success bonus reach back to the
# approach.
gamma: 0.995
gae_lambda: 0.95
learning_rate: lin_3.0e-4
clip_range: 0.2
ent_coef: 0.0
vf_coef: 0.5
max_grad_norm: 0.5
normalize:
  norm_obs: true
  norm_reward: true
  clip_obs: 10.0
eval:
  n_envs: 64
  n_eval_episodes: 256
  eval_freq: 2000000
  deterministic: true
  seed: null  # seed + 10000
  # The paper's frictions, the heights where policies differ (a best model by mean eval reward is kept).
  env_kwargs:
    step_height_range: [0.165, 0.18]
    step_mu_d_range: [1.2, 1.2]
    ground_mu_d_range: [0.5, 0.5]
checkpoint:
  save_freq: 2000000
progress_bar: true
device: cpu
torch_threads: 1
verbose: 1
