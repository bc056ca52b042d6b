# experiment=study's keys of sim=warp (merged only under sim=warp): the throughput levers stay
# off, as they were for the nine runs in results/study/ (conf/experiment/study.yaml).
compile: false
