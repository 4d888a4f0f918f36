"""report: Sec. 6's outputs.

Tables 5-6, Figures 3 and 6-9, the PM walk's animation and the reproduction report.
"""
