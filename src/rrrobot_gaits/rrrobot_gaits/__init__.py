"""RRRobot gaits of the paper, PD tracking, the gait controller and keyboard teleop."""
