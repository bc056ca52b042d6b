# @package _global_
# WTW (paper's baseline, Margolis et al.): the grid adaptive curriculum (Eq 1) without the
# energy gate; payloads stay staged as for AHC, so that only the velocity curriculum differs.
defaults:
  - override /curriculum: grid
  - override /gate: "off"
