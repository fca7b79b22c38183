# The shipped default policy (crawler_gym/models/ppo_crawler_step) as one recipe: the chain of
# configs/ppo_tall_stage{1,2,3}.yaml that made it by hand, each stage's budget in env steps.
#   crawler-gym train --config configs/ppo_crawler_step.yaml --out runs/ppo_crawler_step   (add --resume after a kill)
# Each stage is an overlay over the stage before it (the first over the keys here); 64 envs x 256 steps: 16,384 per
# rollout, and a stage's steps are whole rollouts.
base: ppo.yaml  # the PPO setup of every stage: network, rollouts, gamma, normalization, the env's frictions and gaps
progress_bar: false  # hours of unattended stages: the log lines, not a bar
stages:  # in order, each warm-started from the model the one before it hands on (init: previous)
  - name: stage1  # configs/ppo_tall_stage1.yaml, cut where the shipped policy's stage 1 was (its 8M-step checkpoint)
    seed: 0  # the seed of the shipped policy's stage-1 run
    env_kwargs:  # the training task
      step_height_range: [0.15, 0.21]  # past the 190 mm goal; below 150 mm every speed climbs (nothing to learn)
    eval:  # the evaluation during training: the learning curve and best_model/ (it does not steer training)
      env_kwargs:  # the evaluation's task
        step_height_range: [0.18, 0.20]  # the heights around the 190 mm goal
    total_timesteps: 7995392  # 488 rollouts: the updates the 8,000,000-step checkpoint of the shipped run had made
    learning_rate: lin_3.0e-4_1.8006912e-4  # stage 1's lin_3.0e-4 over its planned 20M steps, cut here: same rates
  - name: stage2  # configs/ppo_tall_stage2.yaml (seed 1), from stage 1's final model
    seed: 1  # the seed of the shipped policy from stage 2 on
    total_timesteps: 2703360  # 165 rollouts: the updates the shipped stage 2 made before its 13-min budget stopped it
    learning_rate: 1.8e-4  # the rate stage 1 ended at, held constant
    eval:  # configs/ppo_tall.yaml's evaluation: cheaper and denser
      n_envs: 128  # one batch of 128 crawlers per evaluation
      n_eval_episodes: 128  # one episode per crawler: cheap enough to evaluate every 1M steps
      eval_freq: 1000000  # a denser learning curve than stage 1's 2M
      env_kwargs:  # the evaluation's task
        step_height_range: [0.175, 0.195]  # the heights of the 190 mm goal
    checkpoint:  # what a resume and the selection can go back to
      save_freq: 1000000  # every 1M steps, as the evaluation
  - name: stage3  # configs/ppo_tall_stage3.yaml (seed 1), from stage 2's final model
    env_kwargs:  # the training task's reward and heights
      failure_penalty: 0.0  # a tip-over then earns what a stall does: only a climb earns more, as the goal ranks them
      step_height_range: [0.17, 0.20]  # the policies climb <= 185 mm already; above 200 mm nothing found climbs
    total_timesteps: 8000000  # 489 rollouts (8,011,776 steps), as each stage-3 run of the shipped policy
  - name: stage3b  # stage 3 again from stage3's final model (the shipped run's second stage-3 run)
  - name: stage3c  # and again from stage3b's (its third, which the shipped policy's checkpoint came from)
    select:  # the shipped policy's selection: the best of all three stage-3 runs' checkpoints on validation gaps
      heights: [0.185, 0.19, 0.195]  # the heights of the 190 mm goal, where the checkpoints differ
      gaps: 32  # validation gaps per height (protocol.VALIDATION_GAPS: 96 episodes per checkpoint)
      include: [stage3, stage3b]  # the earlier stage-3 runs' checkpoints compete too
