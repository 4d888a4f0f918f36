# The conventional method (CM): crawl gait, COM quintic splines under ZMP constraints.
gait:
  samples_per_iteration: 60   # control samples per leg step (paper: 60)
  control_rate_hz: 60.0       # so one leg step lasts 1 s
  shift_samples: 20           # four-leg COM shift; the remaining 40 samples swing one leg
  hip_height: 0.15            # m above the ground
  foot_reach: 0.17            # m beyond L1 along the mounting direction
  swing_height: 0.04          # m
  stride_max: 0.10            # m of body travel per cycle
qp:
  zmp_margin: 0.03            # m kept inside the support polygon
  zmp_samples_per_segment: 10
  solver: piqp
  tolerance: 1.0e-9
