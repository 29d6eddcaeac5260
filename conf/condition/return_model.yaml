# The method: select on the return model's predicted return (kernel size 7).
#
# Every key is the schema's default (pbrl.config.ConditionConfig): name return_model, selection model, model return_model.
