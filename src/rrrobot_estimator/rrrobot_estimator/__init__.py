"""RRRobot unicycle odometry (paper eq. 5) and the odometry node."""
