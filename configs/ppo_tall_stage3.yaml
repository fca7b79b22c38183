# Stage 3 of the nominal recipe: continue each seed's stage-2 policy (configs/ppo_tall_stage2.yaml) without the
# failure penalty, on the heights around the 190 mm goal. The task's rules (80 deg tip cut-off, success criterion)
# are unchanged. Results: docs/measurements/training.md.
#   python -m training.recipes train --config configs/ppo_tall_stage3.yaml --out runs/ppo_tall_stage3 \
#       --seed 1 --minutes 60 --init runs/ppo_tall_stage2
base: ppo_tall_stage2.yaml
env_kwargs:
  # Stage-2 policies wait at the edge of steps they might climb (a tip cost -10, a stall nothing); with 0 a tip-over and
  # a stall earn the same, so only a climb earns more and the return ranks outcomes as the goal does.
  failure_penalty: 0.0
  # 170-200 mm: the policies already climb <= 185 mm; above 200 mm nothing found climbs.
  step_height_range: [0.17, 0.20]
# A step budget, not a wall-clock one; the recipe repeats this stage from its own result (the shipped ppo_crawler_step:
# seed 1, three such runs, the best checkpoint by `python -m training.recipes select`).
total_timesteps: 8000000
