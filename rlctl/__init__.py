"""RL controllers for fixed-wing drones joining a swarm formation."""

import gymnasium

if "rlctl/DroneFormation-v0" not in gymnasium.registry:
    gymnasium.register(
        id="rlctl/DroneFormation-v0", entry_point="rlctl.envs.gym_env:DroneFormationGymEnv"
    )
