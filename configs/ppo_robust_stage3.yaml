# The robust recipe, stage 3 (issue 7 robust goals): configs/ppo_robust.yaml with the nominal stage 3's shaping
# (configs/ppo_tall_stage3.yaml): failure_penalty 0, so a tipped attempt and a wait in front of the step earn the same
# and only a climb earns more. The shipped robust policy (2M steps of randomized training) tipped on most failures at
# 175 mm; this continues a policy for much longer on the randomized world.
#   python benchmarks/recipes.py train --config configs/ppo_robust_stage3.yaml --out /work/runs/ppo_robust3_tall_s0 \
#       --minutes 70 --init /work/runs/ppo_tall_stage3csel_s1
base: ppo_robust.yaml
env_kwargs:
  failure_penalty: 0.0
  # The robust goals are 175 mm (everything together) and 170 mm (each alone): a band around them.
  step_height_range: [0.15, 0.195]
# Measured (2 cores shared; docs/results/robustness/final): seed 0 from the default policy ran 33.6M steps in 75 min;
# its checkpoints on a validation set (170/175/180 mm x 32 random gaps, seed 20261213, on CrawlerStepRandomized-v0
# AND CrawlerStep-v0: a checkpoint chosen on the randomized world alone climbed 38 % at 175 mm without sensor noise)
# peak at 15M steps (161/192) = the shipped crawler_step_robust. Seed 1 (stopped at 13M) scored lower in training
# evals (55-65 % vs 66-77 %); continuing the 23M checkpoint on 165-185 mm only reached 160/192 at best.
