"""Execution: the PD law from joint targets and joint states to efforts, and the joint_executor ROS 2 node."""
