"""Robots that pick: the arm (mink IK) and the floating cup, their motions, and the pick primitive."""
