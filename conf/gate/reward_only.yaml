# r_en in the reward but out of the success test: with `gate=on` the pair isolates the success
# gate (`ahc ablate gate=on,reward_only`), since both train on the same reward.
defaults:
  - "on"
  - _self_
in_success: false
