"""Multi-seed studies and parameter sweeps: plans, run state, runners, results."""
