# Copy Memory, Table 1.
name: copy_memory
history: 4
hidden: [16, 16]
sigma: 0.03
population: 16
children: 16
return_model: {channels: 4, levels: 2, kernel_size: 7}   # 441 parameters, receptive field 19
reward_model: {channels: 10, levels: 2, kernel_size: 1}  # 441 parameters, receptive field 1
