# Graded pairs (pbrl/feedback/grades.py): the perfect teacher's answers with how strong they are.
# |G_a - G_b| / s below 0.1 is "equal", from 0.1 "slightly better", from 0.5 "better", from 1.5
# "much better" (s = the task's return scale, a typical spread within a generation).
name: graded
grades: [0.1, 0.5, 1.5]
