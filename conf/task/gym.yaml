# Any registered gymnasium environment (pbrl/tasks/gym_task.py):
#   python -m pipelines.train task=gym task.env_id=Acrobot-v1 task.observe=[0,1,2,3]
# env_id: a gymnasium id (POPGym's popgym-... ids need `pip install -e '.[popgym]'`, box2d ones '.[box2d]').
# observe: the indices of the observation vector the agent and the model see (null: all; a
#   Discrete observation is one-hot first). max_steps: the time limit (null: the env's registered one).
# vector: sync (gymnasium's SyncVectorEnv) or async (AsyncVectorEnv, a process per sub-env).
# task.env_id is required (pipelines.train names it when it is missing; observe, max_steps and vector
# keep the schema's defaults: null, null, sync).
# The hyperparameters below are ours (not the paper's): Pendulum-xy's policy and model sizes.
name: ${task.env_id}   # the task's name in logs, run folders and figure panels
history: 8
hidden: [32, 32]
sigma: 0.1
return_model: {channels: 12, levels: 3, kernel_size: 7}
reward_model: {channels: 32, levels: 3, kernel_size: 1}
