# @package _global_
# WTW (paper's baseline, Margolis et al.): the grid adaptive curriculum with Walk-These-Ways'
# own update rule and success test (conf/curriculum/grid.yaml, `success.rule`), without the
# energy gate; payloads stay staged as for AHC, so that only the velocity curriculum differs.
defaults:
  - override /curriculum: grid
  - override /gate: "off"
success:
  rule: wtw
