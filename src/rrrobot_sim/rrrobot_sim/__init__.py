"""RRRobot dynamics (yaw and roll-yaw models, RK4) and the simulator node."""
