"""The CliffWorld study of the thesis (drDQN and drDSARSA, exact values)."""
