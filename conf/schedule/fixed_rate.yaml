# One preference per episodes_per_preference training episodes (the paper observed 13-15).
defaults:
  - early_stopping
  - _self_
name: fixed_rate
episodes_per_preference: 14.0
