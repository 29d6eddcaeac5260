# B-Pref's skip teacher: no answer (label skip, never trained on) when both episodes' returns are
# below skip_below; here the task's task.skip_below (an absolute return: both tasks' returns are
# negative, so B-Pref's threshold relative to the mean return does not work).
name: skip
skip_below: ${task.skip_below}
