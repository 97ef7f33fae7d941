"""Trust in a policy: local analysis and consistency checks over the observation grid,
the discretized policy (DISCRETE RL), its exhaustive verification and its C export."""
