# The shipped crawler_gym/models/ppo_crawler_stairs from scratch: configs/ppo_stairs_uniform.yaml, seed 0, cut where
# the shipped run's 55-min wall-clock budget stopped it, as a budget in env steps.
#   crawler-gym train --config configs/ppo_crawler_stairs.yaml --out runs/ppo_crawler_stairs   (--resume after a kill)
base: ppo_stairs_uniform.yaml  # the stairs task without a curriculum, rises 0.15-0.20 m, and the PPO setup
seed: 0  # the shipped run's seed
total_timesteps: 44138496  # 2,694 rollouts: the shipped final model's updates (its budget ran out in the next)
learning_rate: lin_3.0e-4_3.5169024e-5  # the run's lin_3.0e-4 over its planned 50M steps, cut here: the same rates
