"""ahc.envs/robots"""
