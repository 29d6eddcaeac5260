# Ablation: the GA selects on the true return; no model, no preferences.
name: true_return
selection: true_return
model: null
