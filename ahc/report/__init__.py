"""ahc.report"""
