# Stage 2 of the nominal recipe (issue 7 items 3/4/6): continue the stage-1 policy (configs/ppo_tall_stage1.yaml at
# 8M steps: weights, optimizer and VecNormalize statistics) on the same 150-210 mm task at the learning rate the
# stage-1 schedule had reached there (3e-4 x 12/20 = 1.8e-4), held constant (the run is stopped by a wall-clock
# budget); one run per seed.
#   python benchmarks/recipes.py train --config configs/ppo_tall_stage2.yaml --out /work/runs/ppo_tall_stage2_s1 \
#       --seed 1 --minutes 13 --init /work/runs/ppo_high_s0_at_8000000
base: ppo_tall.yaml
learning_rate: 1.8e-4
