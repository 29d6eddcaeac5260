# Copy Memory, Table 1.
name: copy_memory
history: 4
hidden: [16, 16]
sigma: 0.03
population: 16
children: 16
return_model: {channels: 4, levels: 2, kernel_size: 7}   # 441 parameters, receptive field 19
reward_model: {channels: 10, levels: 2, kernel_size: 1}  # 441 parameters, receptive field 1
return_scale: 0.3  # the teacher's s (docs/feedback.md, "Teachers"): a typical spread of returns within one generation
skip_below: -2.0  # teacher=skip: no answer when both returns are below this (docs/feedback.md, "Teachers")
question: "Which agent keeps its action at 0 in steps 0-2, then in steps 3-6 repeats more exactly the four numbers it saw in steps 0-3?"  # shown to a person labelling by hand (teacher=human, analysis.label)
