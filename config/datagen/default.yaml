# Seeded start/goal pairs walked by the conventional method (Algorithm 1).
runs: 400                     # paper: 400
seed: 0
min_distance: 0.2             # m between start and goal
max_distance: 1.25            # m; 7.4 cycles a run (2969 / 400); the paper profiles walk to 1.025 (docs/decisions.md)
runs_per_job: 10              # runs walked by one job, in one process: about 10 s of work
heading_half_width_deg: 180.0  # goal headings within this of the walk (0,0) -> (0,-0.25): 180 all (default profile: 45)
