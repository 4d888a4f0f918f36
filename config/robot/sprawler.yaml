# The 12-DoF sprawling quadruped. Link lengths and hip mounts: the paper's Tables 1-2.
# Everything else is not in the paper; the values are those of a real robot of this size
# (docs/decisions.md, "Robot").
link_lengths: [0.114, 0.1389, 0.2484]    # L1, L2, L3 (m), Table 1
hips:                                     # Table 2: O_i = (X_i, Y_i, 0) and theta_Zi as printed
  - {x: -0.1536, y: 0.1285, theta_z_deg: 39.9}
  - {x: 0.1536, y: 0.1285, theta_z_deg: 129.9}
  - {x: 0.1536, y: -0.1285, theta_z_deg: -39.9}
  - {x: -0.1536, y: -0.1285, theta_z_deg: -129.9}
# radial: theta_Zi = atan2(Y_i, X_i), every leg points away from the body centre (the
# symmetric reading we use); printed: Table 2's angles as they stand.
mounting: radial
body_mass: 3.0                            # kg, with electronics and battery
body_size: [0.30, 0.25, 0.06]             # box x, y, z (m); the hips sit on its rim
link_masses: [0.06, 0.08, 0.05]           # coxa (femur servo), femur (knee servo), tibia (kg)
link_radius: 0.015                        # leg link capsules (m)
foot_radius: 0.015                        # rubber ball at the end of L3 (m)
foot_mass: 0.01                           # kg
joints:                                   # j1 (coxa), j2 (femur), j3 (tibia), all legs
  - {lower: -1.0472, upper: 1.0472, effort: 15.0, velocity: 6.0}   # +-60 deg about z
  - {lower: -1.5708, upper: 1.5708, effort: 15.0, velocity: 6.0}   # +-90 deg, + lowers the femur
  - {lower: 0.0, upper: 2.7925, effort: 15.0, velocity: 6.0}       # 0-160 deg, knee-up branch
lateral_friction: 1.0
spinning_friction: 0.01
rolling_friction: 0.001
