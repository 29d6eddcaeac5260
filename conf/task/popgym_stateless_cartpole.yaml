# POPGym's StatelessCartPole (popgym-PositionOnlyCartPoleEasy-v0): CartPole with position and angle
# only and POPGym's rewards (1/200 per step, as its reward_transform scales them), 200 steps at most.
# Needs: pip install -e '.[popgym]'.
defaults: [gym]
name: popgym_stateless_cartpole
env_id: popgym-PositionOnlyCartPoleEasy-v0
history: 4
hidden: [16, 16]
return_model: {channels: 8, levels: 3, kernel_size: 7}
reward_model: {channels: 16, levels: 3, kernel_size: 1}
