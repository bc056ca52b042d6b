"""ahc.rl"""
