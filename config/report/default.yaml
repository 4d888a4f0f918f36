dpi: 150
relative_tolerance: 0.5       # a reproduced number "matches" within 50% of the paper's
gif_fps: 10                   # the PM walk's animation
gif_width: 480
gif_height: 320
