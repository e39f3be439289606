"""Decision runtime: gait generators, action sets, observations, policy loading (safetensors and ONNX), the dqn_decision and dog-patrol ROS 2 nodes."""
