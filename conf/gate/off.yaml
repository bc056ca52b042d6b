# AHC w/o: r_en removed from the success test and from the reward (paper §V-B ablation).
# The Eq 12 constants stay (from `on`) so r_en is still logged for comparison.
defaults:
  - "on"
  - _self_
in_success: false
in_reward: false
