# Ablation: memoryless policy (history 1) with the true return.
name: no_memory
selection: true_return
model: null
history: 1
