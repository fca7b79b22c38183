# Stage 1 of the nominal recipe (issue 7 items 3/4/6): the coordinator's pilot (/work/runs/ppo_high_s0, started
# 00:56), i.e. configs/ppo.yaml with training heights 150-210 mm and evaluation on 180-200 mm, 20M steps planned with
# a linear learning-rate decay over them; stopped at its 8M-step checkpoint (20.8 min wall time, shared machine) to
# free its core. Stage 2: configs/ppo_tall_stage2.yaml (benchmarks/recipes.py --init <that checkpoint>).
#   python -m training.train --config configs/ppo_tall_stage1.yaml --out /work/runs/ppo_high_s0  (use its 8M checkpoint)
base: ppo.yaml
env_kwargs:
  step_height_range: [0.15, 0.21]
total_timesteps: 20000000
eval:
  env_kwargs:
    step_height_range: [0.18, 0.20]
