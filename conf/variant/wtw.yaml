# @package _global_
# WTW (paper's baseline, Margolis et al.): the grid adaptive curriculum with Walk-These-Ways'
# own update rule and success test (curriculum=grid, `success.rule`), without the
# energy gate, and payloads drawn from Table I's whole span (0-12 kg) from the first iteration.
# The paper trains both "with the same payload randomization range" (§V-A); the staged payload
# curriculum is part of AHC's dual-axis curriculum, and Walk-These-Ways randomises mass from the
# start. Staged payloads would not give WTW that range (docs/history.md, "WTW's payloads");
# `variant=wtw payload=staged` is that reading.
defaults:
  - override /curriculum: grid
  - override /gate: "off"
  - override /payload: fixed
success:
  rule: wtw
