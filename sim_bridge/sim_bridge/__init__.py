"""Perception: the MuJoCo simulation of the Bionic Dog, its reward, and the sim_bridge ROS 2 node."""
