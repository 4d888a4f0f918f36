"""learning: Sec. 5, the per-joint Table-4 MLPs, their fold-stacked training, the joint models.

Nothing here knows the simulator: the trainer reads cycles, the joint models map (S, G) to
joint targets.
"""
