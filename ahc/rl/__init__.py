"""ahc.rl: the learner (PPO + adaptation module), independent of the simulator.

``ahc.rl.ppo.PPO`` (the learner), ``ahc.rl.networks`` (actor, critic, adaptation module, the
export path), ``ahc.rl.normalizer`` (running mean/std), ``ahc.rl.config`` (validators),
``ahc.rl.toy`` (a batched point-mass task for tests).
"""

import warnings

# TorchRL 0.15 warns at import on torch 2.11 / 2.12, which it still supports and which
# pyproject allows (the GPU image has 2.11): informational, not actionable by a user of ahc.
warnings.filterwarnings("ignore", message=r"TorchRL support for torch<2\.13", category=DeprecationWarning)
