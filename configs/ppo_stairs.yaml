# PPO on CrawlerStairs-v0 (flights of 3-5 steps, rise 0.10-0.20 m, run 0.25-0.45 m).
#   python -m training.train --config configs/ppo_stairs.yaml --out runs/ppo_stairs
# The first stairs policy (seed 0, 19.5M steps; docs/results/ceilings/stairs_prior, the planner's prior); it stopped at
# 168 mm, and the shipped ppo_crawler_stairs trains without the curriculum: configs/ppo_stairs_uniform.yaml.
# Values not commented are ppo.yaml's (the CrawlerStep-v0 recipe), kept for comparability.
algo: PPO
env_id: CrawlerStairs-v0
env_kwargs:
  # Terrain curriculum (crawler_gym.envs.curriculum): the rise climbs 10 levels from 0.10 to 0.20 m as each env
  # succeeds, so early training is not drowned in tip-overs on flights the policy cannot climb yet.
  curriculum: true
  rise_range: [0.10, 0.20]
  run_range: [0.25, 0.45]
  n_steps_range: [3, 5]
# A 5-step flight at 0.12 m/s takes ~30 s: the registered 40 s limit in training too.
max_episode_steps: 2000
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
    # Without the curriculum, over the whole rise range (what the sweeps measure).
    curriculum: false
checkpoint:
  save_freq: 2000000
progress_bar: true
device: cpu
torch_threads: 1
verbose: 1
