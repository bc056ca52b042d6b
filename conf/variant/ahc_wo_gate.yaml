# @package _global_
# AHC w/o (paper §V-B): AHC without the energy gate, r_en out of the success test and the reward.
defaults:
  - override /gate: "off"
