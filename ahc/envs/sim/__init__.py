"""ahc.envs/sim"""
