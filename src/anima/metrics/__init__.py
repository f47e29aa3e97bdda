"""Evaluation metrics: pure functions over numpy arrays, one module per task family."""
