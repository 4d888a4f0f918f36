"""planning: Sec. 3, the conventional method (CM).

ZMP and support polygons, the quintic COM QP (piqp), the footstep MIQP, swing and the crawl gait.
"""
