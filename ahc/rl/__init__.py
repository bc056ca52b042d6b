"""ahc.rl: the learner (PPO + adaptation module), independent of the simulator.

``ahc.rl.ppo.PPO`` (the learner), ``ahc.rl.networks`` (actor, critic, adaptation module, the
export path), ``ahc.rl.normalizer`` (running mean/std), ``ahc.rl.config`` (validators).
The batched point-mass task the tests train it on is tests/point_mass.py.
"""
