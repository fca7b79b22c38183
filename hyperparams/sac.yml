# RL Zoo hyperparameters for SAC: the values of configs/sac.yaml (reasons there; checked by tests/test_zoo.py).
#   python -m rl_zoo3.train --algo sac --env CrawlerStep-v0 --gym-packages crawler_gym -conf hyperparams/sac.yml
CrawlerStep-v0: &crawler-step-sac
  n_envs: 32
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  env_kwargs:
    step_height_range: [0.12, 0.19]
    step_mu_d_range: [1.0, 1.4]
    ground_mu_d_range: [0.4, 0.6]
    start_gap_range: [0.10, 0.35]
    # configs/sac.yaml's max_episode_steps (20 s episodes; registered: 1500 steps). An env kwarg: gym.make puts
    # its TimeLimit inside the Zoo's Monitor. An env_wrapper would sit outside it, Monitor would never see the
    # episodes it cuts end, and the Zoo's evaluation (EvalCallback, --optimize) would wait for them forever.
    max_episode_steps: 1000
  normalize: "{'norm_obs': True, 'norm_reward': False, 'clip_obs': 10.0}"
  monitor_kwargs: "dict(info_keywords=('is_success',))"
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  gamma: 0.995
  train_freq: 1
  gradient_steps: 2
  policy_kwargs: "dict(net_arch=[256, 256])"

CrawlerStepRandomized-v0:
  <<: *crawler-step-sac
