# SAC on CrawlerStep-v0: the off-policy candidate of the algorithm comparison.
#   python -m training.train --config configs/sac.yaml --out runs/sac
algo: SAC
env_id: CrawlerStep-v0
# The same task distribution as configs/ppo.yaml (reasons there), so the comparison differs only in the learner.
env_kwargs:
  step_height_range: [0.12, 0.19]
  step_mu_d_range: [1.0, 1.4]
  ground_mu_d_range: [0.4, 0.6]
  start_gap_range: [0.10, 0.35]
# 20 s training episodes as in ppo.yaml.
max_episode_steps: 1000
# 32 crawlers per batch: off-policy learning is bound by gradient steps, not env steps, so a small batch suffices.
n_envs: 32
seed: 0
# About ppo.yaml's wall-clock time: far fewer env steps, each batch paying for two gradient steps.
total_timesteps: 2000000
policy: MlpPolicy
policy_kwargs:
  # SB3's default, written out (the SAC paper's size); wider than PPO's 64 x 64: a Q function of state and action
  # must separate success from tipping within a few cm of approach.
  net_arch: [256, 256]
# 1M transitions = the whole run, nothing is forgotten (~80 MB: obs, next obs, action, reward, done, float32).
buffer_size: 1000000
# 10k random steps first (SAC's default is 100): fill the buffer with varied starts before the critic trains.
learning_starts: 10000
# SB3's default (256), written out: a larger batch costs more per gradient step, for no gain seen.
batch_size: 256
# gamma 0.995 as in ppo.yaml (a climb is 150-400 control steps).
gamma: 0.995
# One collection step of 32 transitions, then 2 gradient steps: an update-to-data ratio of 1/16 that keeps the
# gradient steps (the cost) within ppo.yaml's wall-clock time.
train_freq: 1
gradient_steps: 2
normalize:
  # Observation normalisation as for PPO (the components span mm to rad/s); no reward normalisation: SAC's
  # entropy temperature is tuned against the reward scale, which a moving normaliser would shift.
  norm_obs: true
  norm_reward: false
  clip_obs: 10.0
eval:
  n_envs: 64
  n_eval_episodes: 256
  eval_freq: 200000
  deterministic: true
  seed: null  # seed + 10000
  # As in ppo.yaml: the paper's frictions at the heights where policies differ.
  env_kwargs:
    step_height_range: [0.165, 0.18]
    step_mu_d_range: [1.2, 1.2]
    ground_mu_d_range: [0.5, 0.5]
checkpoint:
  save_freq: 200000
  # Off (~80 MB a checkpoint); a resume without it restarts from an empty buffer.
  save_replay_buffer: false
progress_bar: true
device: cpu
torch_threads: 1
verbose: 1
