# PPO on CrawlerStep-v0: the quick recipe (the shipped default until issue 7's three-stage recipe,
# configs/ppo_tall_stage1-3.yaml, replaced it: 50 % height 177.9 mm here, 192.5 mm there, on the 26-gap grid).
#   python -m training.train --config configs/ppo.yaml --out runs/ppo_main
# Budget: <= 40 min wall time on 2 CPU cores (~24k env steps/s with the evaluations, so 45M steps take ~32 min).
algo: PPO
env_id: CrawlerStep-v0
env_kwargs:
  # Uniform step heights, weighted towards the hard ones: the constant-speed limits are ~162 mm (0.12 m/s) and
  # ~170 mm (0.6 m/s); a creep-then-surge profile climbs ~175 mm, nothing found climbs 185 mm. Lower steps are easy
  # at any speed (the policy generalises down to 100 mm, checked by training.evaluate).
  step_height_range: [0.12, 0.19]
  # The rest are the env's defaults, written out: friction drawn around the paper's concrete / tile pairs
  # (mu_s = 1.2 mu_d), start gaps 0.10-0.35 m, reward weights unchanged (a lower failure_penalty made the
  # policy sloppier in a 10M-step pilot: 37 % vs 66 % eval success on 165-180 mm).
  step_mu_d_range: [1.0, 1.4]
  ground_mu_d_range: [0.4, 0.6]
  start_gap_range: [0.10, 0.35]
# 20 s episodes in training and its EvalCallback (a climb takes 3-8 s; shorter stalls waste fewer steps).
# training.evaluate uses the registered 30 s.
max_episode_steps: 1000
n_envs: 64
seed: 0
total_timesteps: 45000000
policy: MlpPolicy
policy_kwargs:
  net_arch:
    pi: [64, 64]
    vf: [64, 64]
  activation_fn: tanh
# 64 envs x 256 steps = 16384 samples per update, 4 minibatches x 5 epochs: more updates per sample than 128 envs
# (which ran 20 % faster but learned the surge timing more slowly in the pilots).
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
