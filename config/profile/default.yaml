# @package _global_
# Runs `snakemake -c2 all` on a 2-core machine in minutes.
exp: default
profile: default
datagen:
  runs: 200                   # the paper's 400 take twice as long (docs/decisions.md)
  heading_half_width_deg: 45.0  # goals within a quarter circle round the paper's walk, so that
                              # 200 runs meet the 0.02 rad floor (docs/decisions.md, "Dataset")
