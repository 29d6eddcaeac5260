# LunarLander-v3 without its velocities: x, y, angle and the two leg contacts (indices 0, 1, 4, 6, 7).
# Discrete(4) actions; needs box2d: pip install -e '.[box2d]'. The episode ends at a crash or a
# landing, and here after 400 steps (task.max_steps; the registered limit is 1000) to bound the cost.
defaults: [gym]
name: lunarlander_no_velocity
env_id: LunarLander-v3
observe: [0, 1, 4, 6, 7]
max_steps: 400
