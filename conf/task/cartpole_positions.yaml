# CartPole-v1 with the velocities hidden: the agent sees cart position and pole angle (indices 0, 2).
# Discrete(2) actions (argmax over 2 logits); episodes end early when the pole falls (500 steps at most).
defaults: [gym]
name: cartpole_positions
env_id: CartPole-v1
observe: [0, 2]
history: 4
hidden: [16, 16]
return_model: {channels: 8, levels: 3, kernel_size: 7}
reward_model: {channels: 16, levels: 3, kernel_size: 1}
