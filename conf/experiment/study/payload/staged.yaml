# experiment=study's keys of payload=staged (merged only under payload=staged): Eq 10's ΔT = 200
# of its 1300 iterations leaves room for both stage changes (conf/experiment/study.yaml).
advance:
  window: 200
