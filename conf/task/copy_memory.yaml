# Copy Memory, Table 1.
#
# The schema's defaults (pbrl.config.TaskConfig) are this task's Table 1 values: history 4, hidden [16, 16],
# sigma 0.03, population 16, children 16, return model 4 channels x 2 levels, kernel 7 (441 parameters, receptive field 19),
# reward model 10 x 2, kernel 1 (441 parameters, receptive field 1).
return_scale: 0.3  # the teacher's s (docs/feedback.md, "Teachers"): a typical spread of returns within one generation
skip_below: -2.0  # teacher=skip: no answer when both returns are below this (docs/feedback.md, "Teachers")
question: "Which agent keeps its action at 0 in steps 0-2, then in steps 3-6 repeats more exactly the four numbers it saw in steps 0-3?"  # shown to a person labelling by hand (teacher=human, analysis.label)
