# RecurrentPPO (sb3-contrib) on CrawlerStep-v0: PPO's recipe (configs/ppo.yaml, inherited below) with an LSTM policy,
# the recurrent candidate of issue 7 item 3. Only what differs from ppo.yaml is written here.
#   python -m training.train --config configs/recurrent_ppo.yaml --out runs/recurrent_ppo
base: ppo.yaml
algo: RecurrentPPO
# An LSTM can integrate the noisy pitch / pitch-rate readings over time (the robustness case of issue 7), which a
# memoryless MLP cannot.
policy: MlpLstmPolicy
policy_kwargs:
  # 64 units, the MLP's width: the comparison with ppo.yaml changes memory, not capacity.
  lstm_hidden_size: 64
  # Separate actor and critic LSTMs (sb3-contrib's default): the critic's value targets do not perturb the actor's
  # memory.
  enable_critic_lstm: true
  # One hidden layer after the LSTM per head (the LSTM already is the first layer).
  net_arch:
    pi: [64]
    vf: [64]
# About ppo.yaml's wall clock (~35 min, issue 7 item 3): measured 2,200 env steps/s against PPO's 21,000 (fps of
# training_summary.json, 49k- and 164k-step pilots on this machine under the same load), so 4.5M vs 45M steps.
total_timesteps: 4500000
