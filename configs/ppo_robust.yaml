# The robust recipe: configs/ppo_tall.yaml's PPO on CrawlerStepRandomized-v0 (the "everything together" ranges:
# sensor noise, 0-60 ms latency, max_accel x0.7-1.3, mass/inertia x0.8-1.2, contact k/b x0.5-2, CG offsets),
# warm-started from the stage-1 nominal policy (configs/ppo_tall_stage1.yaml at 8M steps) at stage 2's learning rate.
#   python -m training.recipes train --config configs/ppo_robust.yaml --out runs/ppo_robust --minutes 25 \
#       --init <the stage-1 policy at 8M steps>
base: ppo_tall.yaml
env_id: CrawlerStepRandomized-v0
env_kwargs:
  # The robust goals are at 165-175 mm: train a band around them (up to 195 mm, where the nominal policy fails).
  step_height_range: [0.14, 0.195]
# Stage 2's constant rate (configs/ppo_tall_stage2.yaml): where stage 1's decay stood at the policy started from.
learning_rate: 1.8e-4
eval:
  env_kwargs:
    # The randomized world (the registered ranges apply to the eval env too) on the goal heights.
    step_height_range: [0.165, 0.18]
