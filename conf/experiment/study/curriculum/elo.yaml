# experiment=study's keys of curriculum=elo (merged only under curriculum=elo; a grid run has no
# K): the first study's Elo update, pinned, K 64 every iteration (conf/experiment/study.yaml).
k: 64.0
update_every: 1
