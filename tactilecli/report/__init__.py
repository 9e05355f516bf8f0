"""tactilecli.report"""
