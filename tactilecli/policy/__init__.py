"""tactilecli.policy"""
