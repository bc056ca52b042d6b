# Walk-These-Ways grid adaptive curriculum (paper Eq 1; Margolis et al.).
name: grid
# How weights grow (ahc/curriculum/grid.py). `wtw`: WTW's RewardThresholdCurriculum.update as
# its code runs it: every successful matchup adds `increment` to its cell and its 8
# neighbours, and each cell with a success in a step gets one more; capped at 1. `once`: a cell
# with any success and its neighbours get `increment` once per iteration (with `increment: 1`,
# Eq 1 as the paper prints it).
rule: wtw
# WTW's code adds 0.2 per success (go1_gym/envs/base/curriculum.py).
increment: 0.2
