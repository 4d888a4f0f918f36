"""robot: Sec. 2, the sprawling quadruped.

Its parameters (Tables 1-2), its URDF, forward and inverse kinematics.
"""
