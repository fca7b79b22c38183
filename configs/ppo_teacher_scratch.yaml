# A privileged teacher from scratch: configs/ppo.yaml's PPO on CrawlerStepRandomized-v0 with the privileged
# observation (the true state, the crawler's draws, latency, queued commands and frictions after the 9 sensed
# columns), as RMA and legged_gym's teachers are trained: no warm start (a converged policy fine-tuned on the new
# columns barely weights them, see docs/measurements/adaptation.md). Its success is the learning ceiling of the
# randomized world.
#   python -m training.recipes train --config configs/ppo_teacher_scratch.yaml --out runs/ppo_teacher_scratch \
#       --minutes 55
base: ppo.yaml
env_id: CrawlerStepRandomized-v0
env_kwargs:
  privileged_obs: true  # the teacher's input; the eval env inherits it
  step_height_range: [0.14, 0.195]  # the robust recipe's band around its 165-175 mm goals (configs/ppo_robust.yaml)
total_timesteps: 50000000  # the linear rate decay's length: about 55 min at this recipe's speed on 2 cores
eval:
  eval_freq: 1000000  # a learning curve every 1M steps
  env_kwargs:
    step_height_range: [0.165, 0.18]  # the robust recipe's evaluation heights, at the paper's friction (ppo.yaml)
checkpoint:
  save_freq: 1000000  # a resume or a selection can go back to any 1M steps
progress_bar: false  # an unattended run: the log lines, not a bar
