"""Kinematics on the shared description: Pinocchio for FK and Jacobians, mink (on MuJoCo) for IK."""
