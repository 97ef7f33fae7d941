"""RL controllers for fixed-wing drones joining a swarm formation (see README.md)."""
