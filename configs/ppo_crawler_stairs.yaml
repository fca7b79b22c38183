# The shipped crawler_gym/models/ppo_crawler_stairs from scratch: configs/ppo_stairs.yaml, seed 0, cut where the shipped
# run's 40-min wall-clock budget stopped it, as a budget in env steps.
#   crawler-gym train --config configs/ppo_crawler_stairs.yaml --out runs/ppo_crawler_stairs   (--resume after a kill)
base: ppo_stairs.yaml  # the stairs task, its curriculum and the PPO setup
seed: 0  # the shipped run's seed
progress_bar: false  # an unattended run: the log lines, not a bar
total_timesteps: 19464192  # 1,188 rollouts: the shipped final model's updates (its budget ran out in the next)
learning_rate: lin_3.0e-4_1.0535808e-4  # the run's lin_3.0e-4 over its planned 30M steps, cut here: the same rates
