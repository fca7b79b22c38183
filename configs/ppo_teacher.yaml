# The privileged teacher: the robust recipe's last stage (configs/ppo_robust_stage3.yaml) on the privileged
# observation (the true state, the crawler's draws, latency, queued commands and frictions after the 9 sensed
# columns), warm-started from the shipped robust policy (its weights on the sensed columns, zeros on the new ones,
# so training starts from its behaviour). Its success is the learning ceiling of the randomized world.
#   python -m training.recipes train --config configs/ppo_teacher.yaml --out runs/ppo_teacher --minutes 60 \
#       --init crawler_gym/models/crawler_step_robust
base: ppo_robust_stage3.yaml
env_kwargs:
  privileged_obs: true  # the teacher's input; the eval env inherits it
