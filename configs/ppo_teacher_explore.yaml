# The teacher (configs/ppo_teacher.yaml) with more action noise at the start: the robust policy's own std (~0.02 of
# the max speed) explores too little for PPO to learn what the privileged columns are worth; 0.1 (log -2.3) does.
#   python -m training.recipes train --config configs/ppo_teacher_explore.yaml --out runs/ppo_teacher_explore \
#       --minutes 60 --init crawler_gym/models/crawler_step_robust
base: ppo_teacher.yaml
warm_start_log_std: -2.3
