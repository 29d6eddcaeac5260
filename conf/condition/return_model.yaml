# The method: select on the return model's predicted return (kernel size 7).
name: return_model
selection: model
model: return_model
history: null
