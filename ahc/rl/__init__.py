"""ahc.rl: the learner (PPO + adaptation module), independent of the simulator.

``ahc.rl.ppo.PPO`` (the learner), ``ahc.rl.storage`` (its rollout storage and GAE),
``ahc.rl.loss`` (the clipped PPO loss), ``ahc.rl.networks`` (actor, critic, adaptation module,
the export path), ``ahc.rl.normalizer`` (running mean/std), ``ahc.rl.rollout`` (the collection
step) and ``ahc.rl.cuda_graph`` (what it and the update share to record a CUDA graph),
``ahc.rl.config`` (validators).
The batched point-mass task the tests train it on is tests/point_mass.py.
"""
