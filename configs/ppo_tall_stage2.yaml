# Stage 2 of the nominal recipe: continue the stage-1 policy (configs/ppo_tall_stage1.yaml at 8M steps: weights,
# optimizer and VecNormalize statistics) on the same 150-210 mm task; one run per seed.
#   python -m training.recipes train --config configs/ppo_tall_stage2.yaml --out runs/ppo_tall_stage2 \
#       --seed 1 --minutes 13 --init <the stage-1 policy at 8M steps>
base: ppo_tall.yaml
# The rate stage 1's schedule had reached at 8M steps (3e-4 x 12/20), held constant (a wall-clock budget stops the run).
learning_rate: 1.8e-4
