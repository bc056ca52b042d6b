"""ahc.curriculum"""
