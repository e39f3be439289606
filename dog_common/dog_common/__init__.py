"""Ground floor: robot registry and specs, command types, attitude, ROS helpers, parameters and flags from dataclasses, strict JSON."""
