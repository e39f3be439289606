"""Shared test set-up: offscreen rendering and localhost-only DDS discovery."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
