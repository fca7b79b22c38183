# RL Zoo hyperparameters for PPO with an observation history: the values of configs/ppo_history.yaml (ppo.yaml plus
# frame_stack: 4; the Zoo stacks after VecNormalize, as python -m training.train does). Used with --algo ppo:
#   python -m rl_zoo3.train --algo ppo --env CrawlerStep-v0 --gym-packages crawler_gym -conf hyperparams/ppo_history.yml
CrawlerStep-v0: &crawler-step-ppo-history
  n_envs: 64
  n_timesteps: !!float 45e6
  policy: 'MlpPolicy'
  env_kwargs:
    step_height_range: [0.12, 0.19]
    step_mu_d_range: [1.0, 1.4]
    ground_mu_d_range: [0.4, 0.6]
    start_gap_range: [0.10, 0.35]
    # configs/ppo_history.yaml's max_episode_steps (20 s episodes; registered: 1500 steps). An env kwarg: gym.make puts
    # its TimeLimit inside the Zoo's Monitor. An env_wrapper would sit outside it, Monitor would never see the
    # episodes it cuts end, and the Zoo's evaluation (EvalCallback, --optimize) would wait for them forever.
    max_episode_steps: 1000
  # configs/ppo_history.yaml: the last 4 observations.
  frame_stack: 4
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  n_steps: 256
  batch_size: 4096
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: lin_3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=nn.Tanh)"

# Domain randomization comes with the registered id (its kwargs); the learner is the same.
CrawlerStepRandomized-v0:
  <<: *crawler-step-ppo-history
