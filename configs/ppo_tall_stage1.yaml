# Stage 1 of the nominal recipe: configs/ppo.yaml on taller steps; the recipe continues from its 8M-step checkpoint
# (stage 2: configs/ppo_tall_stage2.yaml, python -m training.recipes train --init <that checkpoint>).
#   python -m training.train --config configs/ppo_tall_stage1.yaml --out runs/ppo_tall_stage1  (use its 8M checkpoint)
base: ppo.yaml
env_kwargs:
  # Past the 190 mm goal; below 150 mm every speed climbs (nothing to learn there).
  step_height_range: [0.15, 0.21]
# The planned length, over which ppo.yaml's linear learning-rate decay runs (stage 2 starts at its 8M-step rate).
total_timesteps: 20000000
eval:
  env_kwargs:
    # The heights around the 190 mm goal.
    step_height_range: [0.18, 0.20]
