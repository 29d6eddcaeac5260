# POPGym's RepeatPreviousEasy: a card per step (its suit one-hot, 4 values); the action (Discrete(4))
# must name the suit of the card 4 steps back; 51 steps. Needs: pip install -e '.[popgym]'.
defaults: [gym]
name: popgym_repeat_previous
env_id: popgym-RepeatPreviousEasy-v0
return_model: {channels: 8, levels: 3, kernel_size: 7}
reward_model: {channels: 16, levels: 3, kernel_size: 1}
