# PPO on the stairs from scratch over the rises that need the climbing manoeuvre, drawn uniformly (no curriculum), as
# the step recipe's stage 1 draws its heights (configs/ppo_tall_stage1.yaml).
#   python -m training.recipes train --config configs/ppo_stairs_uniform.yaml --out runs/ppo_stairs_uniform --minutes 55
base: ppo_stairs.yaml  # the stairs task and the PPO setup of the shipped stairs policy
env_kwargs:
  # No curriculum: with one, each sub-env falls back to the rises full speed climbs (about 168 mm) after every
  # failure above them, and the shipped policy drives flat out into the 175 mm risers and tips (no reverse).
  curriculum: false
  rise_range: [0.15, 0.20]  # below 150 mm every speed climbs; the planner's 50 % rise is 188 mm
progress_bar: false  # an unattended run: the log lines, not a bar
eval:
  n_eval_episodes: 128  # flights of up to 2,000 steps: half the stairs recipe's set keeps an evaluation under a minute
  env_kwargs:
    rise_range: [0.17, 0.18]  # the learning goal's rise (175 mm) and one level either side
