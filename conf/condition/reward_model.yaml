# Ablation: a reward model (the same TCN with kernel size 1 and Table 1's wider layers).
name: reward_model
model: reward_model
