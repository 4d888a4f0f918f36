# Walking evaluations (Section 6).
start: [0.0, 0.0]             # m
goal: [0.0, -0.25]            # m
trials: 5
stop_distance: 0.15           # m, Algorithm 1
time_limit: 250.0             # simulated s
fall_angle: 0.6               # rad of |roll| or |pitch|
fall_height: 0.05             # m of body height
seed: 0
