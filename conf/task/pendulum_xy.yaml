# Pendulum-xy, Table 1 (population 16 and children 16 are the schema's defaults).
name: pendulum_xy
history: 8
hidden: [32, 64]
sigma: 0.1
return_model: {channels: 12, levels: 3, kernel_size: 7}  # 5497 parameters, receptive field 43
reward_model: {channels: 32, levels: 3, kernel_size: 1}  # 5761 parameters, receptive field 1
return_scale: 200.0  # the teacher's s (docs/feedback.md, "Teachers"): a typical spread of returns within one generation
skip_below: -1200.0  # teacher=skip: no answer when both returns are below this (docs/feedback.md, "Teachers")
question: "Which pendulum swings up and stays upright with less effort (torque)?"  # shown to a person labelling by hand (teacher=human, analysis.label)
