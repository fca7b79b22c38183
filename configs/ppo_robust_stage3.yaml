# The robust recipe, stage 3: configs/ppo_robust.yaml with the nominal stage 3's shaping (configs/ppo_tall_stage3.yaml),
# continuing a nominal stage-3 policy for much longer on the randomized world (results: docs/results/robustness/final).
#   python -m training.recipes train --config configs/ppo_robust_stage3.yaml --out runs/ppo_robust_stage3 \
#       --minutes 70 --init <a selected nominal stage-3 policy>
# From scratch, the nominal stages included: configs/crawler_step_robust.yaml.
# Its checkpoint is selected on both worlds (one chosen on the randomized world alone climbs less without noise):
#   python -m training.recipes select --run runs/ppo_robust_stage3 --out runs/ppo_robust_stage3_selected \
#       --heights 0.17,0.175,0.18 --env-id CrawlerStepRandomized-v0 --env-id CrawlerStep-v0
base: ppo_robust.yaml
env_kwargs:
  # A tipped attempt and a wait in front of the step earn the same, so only a climb earns more.
  failure_penalty: 0.0
  # A band around the robust goals: 175 mm (everything together) and 170 mm (each perturbation alone).
  step_height_range: [0.15, 0.195]
