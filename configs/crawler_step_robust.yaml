# The shipped crawler_gym/models/crawler_step_robust from scratch: the default policy's recipe, then the robust stage
# of configs/ppo_robust_stage3.yaml on the randomized crawler, selected on both worlds.
#   crawler-gym train --config configs/crawler_step_robust.yaml --out runs/crawler_step_robust   (--resume after a kill)
base: ppo_crawler_step.yaml  # its five stages make the nominal policy this one starts from
stages:
  - base  # stage1 .. stage3c of configs/ppo_crawler_step.yaml
  - name: robust  # configs/ppo_robust_stage3.yaml: the nominal policy continued on CrawlerStepRandomized-v0
    env_id: CrawlerStepRandomized-v0  # every physics draw, latency and sensor noise of the domain randomization
    seed: 0  # the seed of the shipped robust run
    env_kwargs:  # the training task
      step_height_range: [0.15, 0.195]  # a band around the robust goals: 175 mm (all together), 170 mm (each alone)
    eval:  # the evaluation during training
      env_kwargs:  # the evaluation's task
        step_height_range: [0.165, 0.18]  # the robust goals' heights
    total_timesteps: 33603584  # 2,051 rollouts: how far the shipped robust run went (its 75-min cap)
    select:  # the shipped policy's selection: the most successes on both worlds (noise-free too)
      heights: [0.17, 0.175, 0.18]  # the robust goals' heights
      env_ids: [CrawlerStepRandomized-v0, CrawlerStep-v0]  # one chosen on the randomized world alone can lean on noise
