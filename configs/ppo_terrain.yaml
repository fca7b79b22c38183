# PPO on CrawlerTerrain-v0 (5 m procedural courses: steps, slopes up to 30 deg, ditches, slippery patches).
#   python -m training.train --config configs/ppo_terrain.yaml --out runs/ppo_terrain
# The shipped crawler_gym/models/ppo_crawler_terrain: this config, seed 0, its 8M-step checkpoint (the evaluation
# success had levelled off near 1.0 well before it); from scratch with configs/ppo_crawler_terrain.yaml.
# Values not commented are ppo.yaml's (the CrawlerStep-v0 recipe), kept for comparability.
algo: PPO
env_id: CrawlerTerrain-v0
env_kwargs:
  # Terrain curriculum: difficulty 0 -> 1 in 10 levels, up after reaching the goal, down after a failure/time-out.
  curriculum: true
  difficulty_range: [0.0, 1.0]
# 6 m at 0.12 m/s is 50 s: the registered 60 s limit in training too.
max_episode_steps: 3000
n_envs: 64
seed: 0
# Several times the step task's episode length per success: a larger budget than ppo.yaml's 45M (the curriculum's
# mean level in TensorBoard shows whether it suffices).
total_timesteps: 50000000
policy: MlpPolicy
policy_kwargs:
  net_arch:
    pi: [64, 64]
    vf: [64, 64]
  activation_fn: tanh
n_steps: 256
batch_size: 4096
n_epochs: 5
# Episodes of 500-3000 control steps: gamma 0.998 (horizon ~500 steps) lets the success bonus reach the approach.
gamma: 0.998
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
  env_kwargs:
    # Without the curriculum, on uniformly drawn difficulties (what the sweeps measure).
    curriculum: false
checkpoint:
  save_freq: 2000000
progress_bar: true
device: cpu
torch_threads: 1
verbose: 1
