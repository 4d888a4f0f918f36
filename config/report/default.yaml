dpi: 150
relative_tolerance: 0.5       # a reproduced number "matches" within 50% of the paper's
