# Stage 3 of the nominal recipe (issue 7 items 3/4/6): continue each seed's stage-2 policy
# (configs/ppo_tall_stage2.yaml) without the failure penalty, on the heights around the 190 mm goal.
# Why: the stage-2 policies climb 185 mm but wait at the edge of every step from 187.5 mm up until the time limit
# (grid outcomes: all "time_limit"), because a tipped attempt cost -10 and waiting cost nothing. With
# failure_penalty 0 a tip-over and a stall earn the same, so attempting is never worse and only a climb earns the
# success bonus: the return ranks outcomes as the goal does (pilots from the stage-2 tall policy, 190 mm: 0 % ->
# 23 % after 15 min on 150-210 mm -> 31 % after 10 more on 170-200 mm). The task's rules (80 deg tip cut-off,
# success criterion) are unchanged. Results: docs/results/README.md section 4.
#   python benchmarks/recipes.py train --config configs/ppo_tall_stage3.yaml --out /work/runs/ppo_tall_stage3_s1 \
#       --seed 1 --minutes 60 --init /work/runs/ppo_tall_stage2_s1
base: ppo_tall_stage2.yaml
env_kwargs:
  failure_penalty: 0.0
  # 170-200 mm: the policies already climb <= 185 mm; above 200 mm nothing found climbs (single-gap profiles 197.5).
  step_height_range: [0.17, 0.20]
# A step budget, not a wall-clock one (the seeds run side by side with other jobs on 2 cores). Each seed then ran
# this config once more from its own result (16M steps of stage 3; the shipped default ppo_crawler_step: seed 1, 24M).
total_timesteps: 8000000
