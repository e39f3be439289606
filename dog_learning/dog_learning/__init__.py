"""Decision: gait action sets, the Gymnasium env, the DQN agent and trainer, and the dqn_decision ROS 2 node."""

from gymnasium.envs.registration import register

register(id="BionicDog-v0", entry_point="dog_learning.env:BionicDogEnv")
