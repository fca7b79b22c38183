# The default policy's task in two stages and 17.8M env steps (about 20 minutes on 2 cores): the two-stage
# recipe measured against the shipped five-stage one (docs/measurements/training.md).
#   crawler-gym train --config configs/ppo_crawler_step_quick.yaml --out runs/ppo_crawler_step_quick
base: ppo.yaml  # network, rollouts (64 envs x 256 steps), gamma, normalization, the env's frictions and gaps
progress_bar: false  # unattended stages: the log lines, not a bar
eval:  # cheap and dense: one batch of 128 crawlers, one episode each, every 2M steps
  n_envs: 128  # one batch per evaluation
  n_eval_episodes: 128  # one episode per crawler
  env_kwargs:  # the evaluation's task
    step_height_range: [0.175, 0.195]  # the heights of the 190 mm goal
checkpoint:  # what a resume and the selection go back to
  save_freq: 1000000  # nine candidates for the final selection
stages:
  - name: climb  # learn to climb the heights around the goal
    env_kwargs:  # the training task
      step_height_range: [0.15, 0.21]  # past the 190 mm goal; below 150 mm every speed climbs (nothing to learn)
    total_timesteps: 8880128  # 542 rollouts
    learning_rate: lin_3.0e-4_1.8e-4  # to the rate the five-stage recipe's stage 1 had fallen to at its cut
  - name: refine  # then rank a tip-over like a stall and train on the hard heights only
    env_kwargs:  # the training task's reward and heights
      failure_penalty: 0.0  # only a climb earns more than a stall, as the goal ranks them
      step_height_range: [0.17, 0.20]  # the policies climb <= 185 mm already; above 200 mm nothing found climbs
    total_timesteps: 8880128  # 542 rollouts
    learning_rate: 1.8e-4  # held constant, as the five-stage recipe's later stages
    select:  # the model handed on: the best checkpoint of this stage on the validation gaps
      heights: [0.185, 0.19, 0.195]  # the heights of the 190 mm goal, where checkpoints differ
