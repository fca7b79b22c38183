# The shipped crawler_gym/models/ppo_crawler_terrain from scratch: configs/ppo_terrain.yaml, seed 0, to the 8M-step
# checkpoint the shipped model is, as a budget in env steps.
#   crawler-gym train --config configs/ppo_crawler_terrain.yaml --out runs/ppo_crawler_terrain   (--resume after a kill)
base: ppo_terrain.yaml  # the course task and the PPO setup
seed: 0  # the shipped run's seed
progress_bar: false  # an unattended run: the log lines, not a bar
total_timesteps: 7995392  # 488 rollouts: the updates of the shipped 8,000,000-step checkpoint
learning_rate: lin_3.0e-4_2.2004608e-4  # the run's lin_3.0e-4 over its planned 30M steps, cut here: the same rates
