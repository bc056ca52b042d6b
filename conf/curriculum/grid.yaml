# Walk-These-Ways grid adaptive curriculum (paper Eq 1; Margolis et al.).
name: grid
# Weight given to a cell whose matchup succeeds and to its 8 neighbours. Eq 1 sets it to 1
# (the default, as the paper writes it); WTW's code adds 0.2 per success, capped at 1: set
# `increment: 0.2` for that variant. Weights never decay.
increment: 1.0
