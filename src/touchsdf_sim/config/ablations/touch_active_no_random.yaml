# The shipped touch.yaml with every touch of strategy active at recon's suggestions (keys not
# named here keep the shipped values). The shipped procedure touches a random target every 3rd
# touch all the same, because suggestions lie on the fitted shape and a part it has not grown
# (a handle) is found only by chance; this measures what those random touches cost or bring
# (docs/results.md, "Active touch"). `evaluate --strategy active --touch-config THIS`.
touch:
  active_random_every: 0  # never random (the first touch still is: there is no fit yet)
  # its rows were made before session 31 with 16 targets considered per touch (and with the
  # proposals of recon_active_small_pool.yaml)
  guided_max_candidates: 16
