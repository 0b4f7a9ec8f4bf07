"""Experiments: configurations, checkpoints, evaluation, studies, figures."""
