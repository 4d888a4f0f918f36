# The conventional method (CM): crawl gait, COM quintic splines under ZMP constraints, and
# the footstep MIQP over each cycle's discrete choices.
gait:
  control_rate_hz: 60.0       # so one leg step (paper.SAMPLES_PER_ITERATION = 60) lasts 1 s
  hip_height: 0.15            # m above the ground
  foot_reach: 0.17            # m beyond L1 along the mounting direction
  swing_height: 0.04          # m
  stride_max: 0.10            # m of body travel per cycle
  cycle_end: canonical        # or free: where a cycle's COM comes to rest (docs/decisions.md)
  closing_samples: 10         # closing four-leg shift at the end of the last leg step (canonical)
  leg_order: miqp             # the MIQP chooses among the crawl's four lateral sequences;
                              # heading: the one the walking direction gives; fixed: heading 0's
qp:
  zmp_margin: 0.03            # m kept inside the support polygon
  zmp_samples_per_segment: 21 # check samples per spline segment, both ends included
miqp:
  stride_fractions: [1.0]              # candidate strides, of min(stride_max, distance left);
                                       # [1.0, 0.75, 0.5] triples the QPs (docs/decisions.md)
  shift_samples: [15, 20, 25]          # lift-off options of each leg step (samples of four-leg shift)
  switch_timing: shared                # or per_step: each leg step its own lift-off (docs/decisions.md)
  swing_weight: null                   # of the swing feet's squared acceleration; null: leg mass share
  solver: enumerate                    # or scip: the same MIQP by a general MIQP solver
  decide_from: nominal                 # the assignment chosen from the canonical state about the
                                       # measured stance centre; measured: from the measured state
  progress_weight: 20.0                # m/s^3, on the distance left after the cycle (m)
