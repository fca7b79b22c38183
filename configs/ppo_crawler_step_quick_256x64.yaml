# configs/ppo_crawler_step_quick.yaml on 256 envs x 64 steps (the same 16,384 samples per update), for the
# equal-wall-time comparison of rollout shapes in docs/measurements/speed.md: 1.2x the steps for the same minutes.
#   crawler-gym train --config configs/ppo_crawler_step_quick_256x64.yaml --out runs/quick_256x64
base: ppo_crawler_step_quick.yaml  # everything but the rollout shape and the budgets
n_envs: 256  # four times the crawlers per kernel call
n_steps: 64  # 256 x 64 = 16,384; still 3x the GAE horizon (1 / (1 - 0.95 x 0.995) = 19 steps)
stages:
  - name: climb  # as the two-stage recipe's
    env_kwargs:  # the training task
      step_height_range: [0.15, 0.21]  # as the two-stage recipe's
    total_timesteps: 10649600  # 650 rollouts: 1.2x the two-stage recipe's 542
    learning_rate: lin_3.0e-4_1.8e-4  # as the two-stage recipe's
  - name: refine  # as the two-stage recipe's
    env_kwargs:  # the training task's reward and heights
      failure_penalty: 0.0  # as the two-stage recipe's
      step_height_range: [0.17, 0.20]  # as the two-stage recipe's
    total_timesteps: 10649600  # 650 rollouts
    learning_rate: 1.8e-4  # as the two-stage recipe's
    select:  # as the two-stage recipe's
      heights: [0.185, 0.19, 0.195]  # as the two-stage recipe's
