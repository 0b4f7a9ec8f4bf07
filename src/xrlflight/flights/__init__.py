"""Flying, evaluating and verifying a trained agent."""
