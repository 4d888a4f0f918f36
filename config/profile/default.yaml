# @package _global_
# Runs `snakemake -c2 all` on a 2-core machine in minutes.
exp: default
profile: default
datagen:
  runs: 200                   # 400 runs take about 7.5 min here (docs/decisions.md)
