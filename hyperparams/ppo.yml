# RL Zoo (rl_zoo3) hyperparameters for crawler_gym: the Zoo's format, the values of configs/ppo.yaml (reasons there;
# tests/test_zoo.py checks that both agree and that the Zoo trains with this entry, not its generic defaults).
#   python -m rl_zoo3.train --algo ppo --env CrawlerStep-v0 --gym-packages crawler_gym -conf hyperparams/ppo.yml \
#       --eval-env-kwargs step_height_range:"(0.165,0.18)" step_mu_d_range:"(1.2,1.2)" ground_mu_d_range:"(0.5,0.5)" \
#       max_episode_steps:1000
# The Zoo builds its evaluation env from --eval-env-kwargs (or --env-kwargs) alone, never from env_kwargs below, and
# either flag replaces env_kwargs whole: give max_episode_steps there too, or the registered 1500 steps apply.
# The Zoo steps single envs in a DummyVecEnv (one physics call per crawler), so it is slower than
# python -m training.train, which runs the same crawlers in one batch.
CrawlerStep-v0: &crawler-step-ppo
  n_envs: 64
  n_timesteps: !!float 45e6
  policy: 'MlpPolicy'
  env_kwargs:
    step_height_range: [0.12, 0.19]
    step_mu_d_range: [1.0, 1.4]
    ground_mu_d_range: [0.4, 0.6]
    start_gap_range: [0.10, 0.35]
    # configs/ppo.yaml's max_episode_steps (20 s episodes; registered: 1500 steps). An env kwarg: gym.make puts
    # its TimeLimit inside the Zoo's Monitor. An env_wrapper would sit outside it, Monitor would never see the
    # episodes it cuts end, and the Zoo's evaluation (EvalCallback, --optimize) would wait for them forever.
    max_episode_steps: 1000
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
  <<: *crawler-step-ppo
