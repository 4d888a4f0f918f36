# @package _global_
# Runs `snakemake -c2 all` on a 2-core machine in minutes.
exp: default
profile: default
datagen:
  runs: 200                   # the paper's 400 take twice as long (docs/decisions.md)
