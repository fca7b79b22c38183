# Stage 3 of the nominal recipe (issue 7 items 3/4/6): continue each seed's stage-2 policy
# (configs/ppo_tall_stage2.yaml) without the failure penalty, on the heights around the 190 mm goal.
# Why: the stage-2 policies climb 185 mm but wait at the edge of every step from 187.5 mm up until the time limit
# (grid outcomes: all "time_limit"), because a tipped attempt cost -10 and waiting cost nothing. With
# failure_penalty 0 a tip-over and a stall earn the same, so attempting is never worse and only a climb earns the
# success bonus: the return ranks outcomes as the goal does (pilot from the shipped tall policy: 0 % -> 31 % at
# 190 mm after 15 + 10 min). The task's rules (80 deg tip cut-off, success criterion) are unchanged.
#   python benchmarks/recipes.py train --config configs/ppo_tall_stage3.yaml --out /work/runs/ppo_tall_stage3_s1 \
#       --seed 1 --minutes 60 --init /work/runs/ppo_tall_stage2_s1
base: ppo_tall_stage2.yaml
env_kwargs:
  failure_penalty: 0.0
  # 170-200 mm: the policies already climb <= 185 mm; above 200 mm nothing found climbs (single-gap profiles 197.5).
  step_height_range: [0.17, 0.20]
# A step budget, not a wall-clock one (the seeds run side by side with other jobs on 2 cores); the pilot
# (shipped tall policy, 170-200 mm) stopped improving after ~4M steps.
total_timesteps: 8000000
