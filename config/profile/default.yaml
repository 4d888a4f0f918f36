# @package _global_
# Runs `snakemake -c2 all` on a 2-core machine in minutes.
exp: default
profile: default
