# B-Pref's oracle (the paper's teacher): the higher true return wins, equal returns are a tie.
# Keys (pbrl/feedback/teacher.py, applied in this order): gamma, skip_below, beta, eps_mistake, eps_equal;
# return_scale null = the task's task.return_scale.
#
# Every key is the schema's default (pbrl.config.TeacherConfig).
