# experiment=paper's keys of sim=warp (merged only under sim=warp): torch.compile of the
# simulator's resets, one of the throughput levers conf/experiment/paper.yaml turns on.
compile: true
