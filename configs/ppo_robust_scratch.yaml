# The control of configs/ppo_teacher_scratch.yaml: the same PPO from scratch on CrawlerStepRandomized-v0 without the
# privileged observation (plain domain randomization), so that the two learning curves differ in the observation only.
#   python -m training.recipes train --config configs/ppo_robust_scratch.yaml --out runs/ppo_robust_scratch --minutes 55
base: ppo_teacher_scratch.yaml
env_kwargs:
  privileged_obs: false  # the 9 sensed columns alone
