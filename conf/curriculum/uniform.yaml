# Control: every cell of the grid active from the start, sampled uniformly.
name: uniform
