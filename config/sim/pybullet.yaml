# The PyBullet world used by data generation and by the evaluations.
physics_hz: 180.0             # 3 steps per control sample; 240 Hz tracks alike at 3/4 the speed (docs)
gravity: 9.81
solver_iterations: 25           # PyBullet: 50; 25 tracks the planned ZMP as well (docs)
actuator: position            # position: PyBullet position control; pd_torque: explicit PD
position_gain: 0.667          # 0.5 at 240 Hz: the same correction per second
velocity_gain: 1.0
friction_anchor: true         # without it stance feet creep 1-2 cm per leg step
friction_erp: 0.4             # Bullet: 0.2, under which anchored feet still slip 1-2 cm at 180 Hz
