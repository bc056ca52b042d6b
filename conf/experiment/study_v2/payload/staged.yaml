# experiment=study_v2's keys of payload=staged (merged only under payload=staged): the first
# study's ΔT = 200 (conf/experiment/study/payload/staged.yaml).
advance:
  window: 200
