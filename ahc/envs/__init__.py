"""ahc.envs"""
