"""The ROS 2 face of the twin: thin nodes between messages and :mod:`quad_sim.core`."""
