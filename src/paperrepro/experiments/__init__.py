"""experiments: the paper's experiments on top of the simulator.

Sec. 4 (data generation, Algorithm 1 over seeded start/goal pairs, and the cleaning of runs
into walking cycles) and Sec. 6 (the seeded evaluation trials and held-out pairs of CM and PM).
"""
