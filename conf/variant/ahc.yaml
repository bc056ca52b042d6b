# @package _global_
# AHC (paper §III): the Elo/PFSP velocity curriculum, staged payloads, energy gate on. It is the
# default configuration, so this file changes nothing; it exists so that a sweep can name it
# (`ahc ablate variant=ahc,wtw`, `ahc ablate paper`) beside the variants that do change it.
