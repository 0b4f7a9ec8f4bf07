"""Learning: the stacked Q-network ensemble, replay, the drDQN update, the training loops."""
