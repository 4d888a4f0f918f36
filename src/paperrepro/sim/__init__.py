"""sim: the simulator side of Algorithm 1.

The PyBullet world, the closed-loop walk, and the two policies (CM, the planner; PM, the joint
models) behind one protocol.
"""
