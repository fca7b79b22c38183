# RecurrentPPO (sb3-contrib) on CrawlerStep-v0: PPO's recipe (configs/ppo.yaml, inherited below) with an LSTM policy,
# the recurrent candidate of the algorithm comparison. Only what differs from ppo.yaml is written here.
#   python -m training.train --config configs/recurrent_ppo.yaml --out runs/recurrent_ppo
base: ppo.yaml
algo: RecurrentPPO
# An LSTM can integrate the noisy pitch / pitch-rate readings over time (the robustness case), which a memoryless
# MLP cannot.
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
# A tenth of ppo.yaml's 45M steps for about its wall-clock time: an LSTM policy is far slower per env step (compare
# the fps in the runs' training_summary.json).
total_timesteps: 4500000
