# Smoke test of RecurrentPPO (tests/test_training.py): the PPO smoke config with an LSTM policy.
base: ppo_smoke.yaml
algo: RecurrentPPO
policy: MlpLstmPolicy
policy_kwargs:
  lstm_hidden_size: 16
