"""The RRRobot interface contract as code: names, QoS, parameters, CDR messages, MCAP bags."""
