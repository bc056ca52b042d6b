# No logger: metrics.csv (and train.log) only.
name: none
