"""seapick common code: messages, bus, clock, config, kinematics."""
