# experiment=quick's keys of payload=staged (merged only under payload=staged): a short run, so
# the saturation window shrinks with it (Eq 10's ΔT in iterations).
advance:
  window: 30
