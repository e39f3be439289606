"""Learning: the Gymnasium env (BionicDog-v0), vector envs, the DQN agent and trainer, evaluation, reports and export."""

from gymnasium.envs.registration import register

register(id="BionicDog-v0", entry_point="dog_learning.env:BionicDogEnv")
