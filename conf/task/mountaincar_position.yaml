# MountainCarContinuous-v0 with the velocity hidden: the agent sees the car's position (index 0).
# Box(1) action in [-1, 1] (clipped); the episode ends at the goal, and here after 300 steps
# (task.max_steps; the registered limit is 999) to bound the cost: the goal is reachable in ~100.
defaults: [gym]
name: mountaincar_position
env_id: MountainCarContinuous-v0
observe: [0]
max_steps: 300
hidden: [16, 16]
return_model: {channels: 8, levels: 3, kernel_size: 7}
reward_model: {channels: 16, levels: 3, kernel_size: 1}
