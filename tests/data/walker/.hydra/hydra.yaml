hydra:
  runtime:
    choices:
      experiment: quick
      report: default
      ablate: default
      variant: ahc
      eval: default
      algo: ppo
      env: velocity
      sim: mujoco
      robot: go2
      gate: 'on'
      payload: staged
      curriculum: elo
