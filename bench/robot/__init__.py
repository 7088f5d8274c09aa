"""Robots that execute grasps: a parallel-jaw gripper, floating or on a UR5."""
