# experiment=study_v2's keys of sim=warp (merged only under sim=warp): experiment=paper's
# throughput levers, on for every run (conf/experiment/study_v2.yaml).
compile: true
