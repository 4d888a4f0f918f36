# @package _global_
# One repeat of the paper's protocol: the paper profile with one repeat of its 4-fold
# RepeatedKFold (400 runs, milestones 100 to 10,000 epochs, batch size 1): 48 fold models
# instead of 11,520, the whole epoch sweep on one machine.
defaults:
  - paper
  - _self_
exp: paper1
profile: paper1
train:
  n_repeats: 1
