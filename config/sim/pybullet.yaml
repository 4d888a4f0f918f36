# The PyBullet world used by data generation and by the evaluations.
physics_hz: 240.0
gravity: 9.81
solver_iterations: 25           # PyBullet: 50; 25 tracks the planned ZMP as well (docs)
actuator: position            # position: PyBullet position control; pd_torque: explicit PD
position_gain: 0.5
velocity_gain: 1.0
friction_anchor: true         # without it stance feet creep 1-2 cm per leg step
