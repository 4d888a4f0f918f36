# The experiment's configuration. Hydra composes the groups below, then the profile adjusts
# them. The schema (types, ranges, allowed values) is src/paperrepro/config.py.
defaults:
  - _self_
  - robot: sprawler
  - planner: crawl
  - sim: pybullet
  - datagen: default
  - train: default
  - eval: default
  - report: default
  - profile: default

seed: 0
