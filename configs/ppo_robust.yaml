# The robust recipe (issue 7 items 3/6): configs/ppo_tall.yaml's PPO on CrawlerStepRandomized-v0 (the issue's
# "everything together" ranges: sensor noise, 0-60 ms latency, max_accel x0.7-1.3, mass/inertia x0.8-1.2, contact
# k/b x0.5-2, CG offsets), continued from the stage-1 nominal policy (configs/ppo_tall_stage1.yaml at 8M steps) by
# benchmarks/recipes.py --init, at stage 2's learning rate.
#   python benchmarks/recipes.py train --config configs/ppo_robust.yaml --out /work/runs/ppo_robust_s0 --minutes 25 \
#       --init /work/runs/ppo_high_s0_at_8000000
base: ppo_tall.yaml
env_id: CrawlerStepRandomized-v0
env_kwargs:
  # The robust goals are at 165-175 mm: train a band around them (up to 195 mm, where the nominal policy fails).
  step_height_range: [0.14, 0.195]
learning_rate: 1.8e-4
eval:
  env_kwargs:
    # The randomized world (the registered ranges apply to the eval env too) on the goal heights.
    step_height_range: [0.165, 0.18]
