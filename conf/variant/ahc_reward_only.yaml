# @package _global_
# AHC reward-only: AHC with r_en in the reward but not in the success test (gate=reward_only,
# ahc/curriculum/config.py). Beside AHC (both) and AHC w/o (neither) it splits a power saving into the
# reward term's share (this vs AHC w/o) and the gate's (AHC vs this); the paper ran no such arm.
defaults:
  - override /gate: reward_only
