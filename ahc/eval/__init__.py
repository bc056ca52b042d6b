"""ahc.eval"""
