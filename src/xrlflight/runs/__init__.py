"""Training runs and their files: the configuration, checkpoints, agent files, the host driver."""
