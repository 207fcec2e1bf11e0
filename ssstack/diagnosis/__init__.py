"""Measured data against the model: comparison, predictions with measurement effects, the diagnosis of causes, synthetic truth."""
